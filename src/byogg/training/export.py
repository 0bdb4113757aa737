"""ONNX export of a trained network, checked against torch with onnxruntime.

The exported graph follows the ``tiny`` ONNX contract (:mod:`byogg.depth.tiny`): inputs ``image``
(N, 3, H, W) and ``intrinsics`` (N, 4), output ``depth`` (N, 1, H, W); N, H and W are dynamic.
"""

from __future__ import annotations

import os
import warnings
from pathlib import Path

import numpy as np
import onnxruntime as ort
import torch
from torch import nn

from byogg.errors import WeightsError
from byogg.io.atomic import atomic_path

__all__ = ["export_onnx", "compare_onnx"]


def export_onnx(
    model: nn.Module,
    path: str | Path,
    size_wh: tuple[int, int] = (160, 120),
    *,
    opset: int = 17,
    check: bool = True,
    tol: float = 1e-4,
    metadata: dict[str, str] | None = None,
) -> float:
    """Export ``model`` (eval mode, CPU) to ``path`` (written atomically) and compare it with torch.

    The file's metadata holds ``input_size_wh`` (``"W H"``: the size the ``tiny`` component resizes
    frames to by default) and ``metadata``'s entries.

    Returns:
        The largest absolute difference (metres) between onnxruntime and torch on a seeded random input
        (0.0 when ``check`` is False).

    Raises:
        WeightsError: the difference exceeds ``tol``.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    model = model.eval().cpu()
    w, h = size_wh
    image = torch.rand(1, 3, h, w, generator=torch.Generator().manual_seed(0))
    K = torch.tensor([[0.95 * w, 0.95 * w, (w - 1) / 2, (h - 1) / 2]], dtype=torch.float32)
    with atomic_path(path) as tmp:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            torch.onnx.export(
                model,
                (image, K),
                os.fspath(tmp),
                input_names=["image", "intrinsics"],
                output_names=["depth"],
                dynamic_axes={
                    "image": {0: "n", 2: "h", 3: "w"},
                    "intrinsics": {0: "n"},
                    "depth": {0: "n", 2: "h", 3: "w"},
                },
                opset_version=opset,
                dynamo=False,
            )
        _add_metadata(
            tmp, {"input_size_wh": f"{w} {h}", "producer": "byogg.training.export", **(metadata or {})}
        )
        diff = compare_onnx(model, tmp, image, K) if check else 0.0
        if diff > tol:
            raise WeightsError(f"{path}: ONNX export differs from torch by {diff:.3g} m (> {tol:g})")
    return diff


def _add_metadata(path: Path, entries: dict[str, str]) -> None:
    import onnx  # the torch extra's onnx package, needed only when exporting

    m = onnx.load(os.fspath(path))
    for k, v in entries.items():
        p = m.metadata_props.add()
        p.key, p.value = str(k), str(v)
    onnx.save(m, os.fspath(path))


def compare_onnx(
    model: nn.Module, onnx_path: str | Path, image: torch.Tensor, intrinsics: torch.Tensor
) -> float:
    """Max absolute difference between ``model`` and the ONNX file on one input (onnxruntime, CPU)."""
    sess = ort.InferenceSession(os.fspath(onnx_path), providers=["CPUExecutionProvider"])
    with torch.no_grad():
        ref = model.eval()(image, intrinsics).numpy()
    (out,) = sess.run(None, {"image": image.numpy(), "intrinsics": intrinsics.numpy()})
    return float(np.max(np.abs(out - ref)))
