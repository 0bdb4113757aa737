"""DPVO's checkpoint ``dpvo.pth``: its layout, and strict loading into :class:`~byogg.odometry.dpvo.net.DPVONet`.

Layout: ``torch.save`` of the state dict of a ``DataParallel``-wrapped ``VONet``, so every key starts
with ``module.``; besides the network's 94 tensors it may hold ``module.update.lmbda`` (a parameter
that the published code no longer defines). The reference's loader strips ``module.`` and drops
every key containing ``update.lmbda``; this one does the same and then requires exactly the
network's keys and shapes (one :class:`~byogg.errors.WeightsError` line otherwise). The file is read
with ``torch.load(weights_only=True)`` (tensors only). Needs torch.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
import torch

from byogg.errors import WeightsError, check_weights_layout
from byogg.odometry.dpvo.config import DPVO_LAYOUT, DPVO_WEIGHTS_SOURCE
from byogg.odometry.dpvo.net import DPVONet

__all__ = ["expected_layout", "official_state_dict", "strip_official", "load_network", "random_network",
           "seeded_state_dict"]


def expected_layout() -> dict[str, tuple[int, ...]]:
    """The network's tensor names (without ``module.``) -> shapes, in module order."""
    return {k: tuple(v.shape) for k, v in DPVONet().state_dict().items()}


def official_state_dict(net: DPVONet, *, lmbda: bool = True) -> dict[str, torch.Tensor]:
    """``net``'s weights in the official layout (``module.`` prefix, optional ``module.update.lmbda`` (1,))."""
    out = {f"module.{k}": v.detach().clone() for k, v in net.state_dict().items()}
    if lmbda:
        out["module.update.lmbda"] = torch.zeros(1)
    return out


def strip_official(sd: Mapping[str, Any]) -> dict[str, Any]:
    """The reference's renaming: drop keys containing ``update.lmbda``, remove ``module.``."""
    return {k.replace("module.", ""): v for k, v in sd.items() if "update.lmbda" not in k}


def _read(path: str | Path) -> dict[str, torch.Tensor]:
    p = Path(path)
    if not str(path) or not p.is_file():
        raise WeightsError(
            f"dpvo weights file not found: {str(path) or '(none given: set the weights param, e.g. --set pipeline.odometry.params.weights=PATH)'}; "
            f"expected {DPVO_LAYOUT}; official weights: {DPVO_WEIGHTS_SOURCE}"
        )
    try:
        obj = torch.load(str(p), map_location="cpu", weights_only=True)
    except Exception as exc:  # unpickling and format errors of every kind
        msg = str(exc).strip().splitlines()[0][:160] if str(exc).strip() else type(exc).__name__
        raise WeightsError(f"{p}: cannot be read as a checkpoint ({type(exc).__name__}: {msg}); expected {DPVO_LAYOUT}") from exc
    if not isinstance(obj, Mapping) or not obj or not all(isinstance(v, torch.Tensor) for v in obj.values()):
        raise WeightsError(f"{p}: expected a state dict (names -> tensors), got {type(obj).__name__}; expected {DPVO_LAYOUT}")
    return dict(obj)


def load_network(path: str | Path, device: str | torch.device = "cpu") -> DPVONet:
    """Read ``dpvo.pth`` and load it strictly into a new :class:`DPVONet` on ``device`` (eval mode, float32).

    Raises:
        WeightsError: a missing file (naming where the official weights come from), an unreadable
            one, or one whose keys or shapes are not the network's.
    """
    sd = strip_official(_read(path))
    net = DPVONet()
    check_weights_layout({k: tuple(v.shape) for k, v in sd.items()}, expected_layout(), path=path,
                         what="DPVO's VONet", hint=f"expected {DPVO_LAYOUT}")
    net.load_state_dict({k: v.float() for k, v in sd.items()}, strict=True)
    return net.to(device).eval()


def random_network(seed: int) -> DPVONet:
    """A :class:`DPVONet` with PyTorch's default initialisation drawn from ``seed`` (global RNG left as it was)."""
    with torch.random.fork_rng(devices=[]):
        torch.manual_seed(seed)
        return DPVONet().eval()


def seeded_state_dict(seed: int, layout: Mapping[str, tuple[int, ...]] | None = None) -> dict[str, torch.Tensor]:
    """Random float32 tensors for ``layout`` (default: the network's) drawn by numpy from ``seed``, in key order.

    Weights ~ N(0, 1 / fan_in), biases ~ N(0, 0.1^2), LayerNorm gains 1 + N(0, 0.1^2): the same
    numbers on every machine and torch version, so a fixture needs to hold only the seed.
    """
    rng = np.random.default_rng(seed)
    out: dict[str, torch.Tensor] = {}
    for k, shape in (layout or expected_layout()).items():
        if len(shape) >= 2:
            a = rng.standard_normal(shape) / np.sqrt(float(np.prod(shape[1:])))
        elif k.endswith("weight"):  # LayerNorm gain
            a = 1.0 + 0.1 * rng.standard_normal(shape)
        else:
            a = 0.1 * rng.standard_normal(shape)
        out[k] = torch.from_numpy(a.astype(np.float32))
    return out
