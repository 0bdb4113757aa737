"""Helpers shared by the learned (torch) depth estimators. torch is imported inside the functions
(``require_package``), so that ``import byogg.depth`` works without the torch extra."""

from __future__ import annotations

from typing import Any

import numpy as np

from byogg.depth.checkpoints import check_weights_file
from byogg.errors import ConfigError, InputError, require_package
from byogg.types import DepthMap
from byogg.validate import fail

__all__ = ["resolve_device", "check_device_name", "check_image_rgb_u8", "random_init", "resize_back"]


def resolve_device(device: str, *, component: str = "", field: str | None = None) -> Any:
    """A torch device from a config name: "auto" (CUDA when available, else CPU), "cpu", "cuda", "cuda:N".

    Args:
        device: the config value.
        component: depth component whose config holds it (the error names ``depth.<component>.device``).
        field: the config field to name instead (e.g. ``"train.device"``).

    Raises:
        ConfigError: CUDA asked for but not available.
    """
    torch = require_package("torch", "torch")
    if device == "auto":
        return torch.device("cuda" if torch.cuda.is_available() else "cpu")
    if device.startswith("cuda") and not torch.cuda.is_available():
        name = field or f"depth.{component}.device"
        raise ConfigError(f"{name}: {device!r} requested but CUDA is not available; use 'auto' or 'cpu'")
    return torch.device(device)


def check_device_name(device: str, *, component: str) -> None:
    """Validate a device string in a config (no torch needed)."""
    if not (
        device in ("auto", "cpu") or device == "cuda" or (device.startswith("cuda:") and device[5:].isdigit())
    ):
        fail(f"depth.{component}.device", "'auto', 'cpu', 'cuda' or 'cuda:N'", device)


def check_image_rgb_u8(image: Any, *, component: str) -> np.ndarray:
    """The image as (H, W, 3) uint8.

    Raises:
        InputError: not a numpy array of that shape and dtype (one line: what was received).
    """
    if not isinstance(image, np.ndarray):
        raise InputError(
            f"depth.{component}: expected an (H, W, 3) uint8 RGB image, got {type(image).__name__}"
        )
    if image.ndim != 3 or image.shape[2] != 3 or image.dtype != np.uint8:
        raise InputError(
            f"depth.{component}: expected an (H, W, 3) uint8 RGB image, got shape {image.shape} dtype {image.dtype}"
        )
    if image.shape[0] < 2 or image.shape[1] < 2:
        raise InputError(f"depth.{component}: image too small ({image.shape[1]}x{image.shape[0]} px)")
    return image


def random_init(build: Any, seed: int) -> Any:
    """Call ``build()`` with torch's RNG seeded to ``seed``, restoring the global RNG state afterwards."""
    torch = require_package("torch", "torch")
    with torch.random.fork_rng(devices=[]):
        torch.manual_seed(seed)
        return build()


def resize_back(t: Any, hw: tuple[int, int], *, align_corners: bool) -> np.ndarray:
    """(1, 1, h, w) tensor -> (H, W) float32 numpy by bilinear interpolation (no-op when the size matches)."""
    torch = require_package("torch", "torch")
    if tuple(t.shape[-2:]) != tuple(hw):
        t = torch.nn.functional.interpolate(t, size=tuple(hw), mode="bilinear", align_corners=align_corners)
    return t[0, 0].float().cpu().numpy().astype(np.float32)


def build_network(
    build: Any,
    *,
    weights: Any,
    random_weights: bool,
    seed: int,
    layout: str,
    source: str,
    load: Any,
    device: str,
    component: str,
) -> tuple[Any, Any]:
    """Build a torch depth network, fill it (strict checkpoint load or seeded random init), move it.

    The weights file is checked before the network is built, so a wrong path fails at once.

    Returns:
        ``(net in eval mode, torch device)``.
    """
    if random_weights:
        net = random_init(build, seed)
    else:
        check_weights_file(weights, layout=layout, source=source)
        net = build()
        load(net, weights)
    dev = resolve_device(device, component=component)
    return net.to(dev).eval(), dev


def banded_depth_map(depth_m: np.ndarray, intrinsics: Any, min_m: float, max_m: float) -> Any:
    """A :class:`~byogg.types.DepthMap` valid where ``min_m < depth < max_m`` (0 elsewhere)."""
    valid = np.isfinite(depth_m) & (depth_m > min_m) & (depth_m < max_m)
    return DepthMap(
        depth_m=np.where(valid, depth_m, 0.0).astype(np.float32), valid_mask=valid, intrinsics=intrinsics
    )
