"""Helpers shared by the learned (torch) depth estimators. torch is imported inside the functions."""

from __future__ import annotations

from typing import Any

import numpy as np

from byogg.errors import ConfigError, InputError, require_package

__all__ = ["resolve_device", "check_device_name", "check_image_rgb_u8", "random_init", "resize_back"]


def resolve_device(device: str, *, component: str) -> Any:
    """A torch device from a config name: "auto" (CUDA when available, else CPU), "cpu", "cuda", "cuda:N".

    Raises:
        ConfigError: CUDA asked for but not available.
    """
    torch = require_package("torch", "torch")
    if device == "auto":
        return torch.device("cuda" if torch.cuda.is_available() else "cpu")
    if device.startswith("cuda") and not torch.cuda.is_available():
        raise ConfigError(
            f"depth.{component}.device: {device!r} requested but CUDA is not available; use 'auto' or 'cpu'"
        )
    return torch.device(device)


def check_device_name(device: str, *, component: str) -> None:
    """Validate a device string in a config (no torch needed)."""
    if not (
        device in ("auto", "cpu") or device == "cuda" or (device.startswith("cuda:") and device[5:].isdigit())
    ):
        raise ConfigError(
            f"depth.{component}.device: expected 'auto', 'cpu', 'cuda' or 'cuda:N', got {device!r}"
        )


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
