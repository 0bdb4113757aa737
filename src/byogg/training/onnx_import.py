"""A trainable ``tiny`` network from an exported ONNX file (the shipped weights), to fine-tune it.

The package ships only ``tiny_depth.onnx``, whose export folded every BatchNorm into the convolution before
it: ``y = W' x + b'`` with ``W' = W gamma / sigma`` and ``b' = beta - mu gamma / sigma``. Folding loses the
BatchNorm statistics, so the network is *unfolded* with data:

1. the ONNX convolutions are matched, in graph order, to the torch network's convolutions in the order its
   forward runs them (shapes checked: any other file is a one-line :class:`~byogg.errors.WeightsError`);
2. the per-channel mean ``m`` and standard deviation ``s`` of each folded convolution's output ``W' x`` are
   measured on calibration images, in one pass (every layer sees exactly what it sees in the ONNX graph);
3. each convolution becomes ``W' / s`` (unit variance at its output, as a BatchNorm-trained network has; a
   channel that does not vary keeps its scale) and its BatchNorm ``running_mean = m / s``,
   ``running_var = (sigma / s)^2``, ``gamma = s sqrt(running_var + eps)``, ``beta = m + b'``, which gives back
   ``W' x + b'`` exactly in eval mode and, in train mode, on batches whose statistics are those of the
   calibration images.

Why written here: no library unfolds BatchNorm from an ONNX graph into a PyTorch module; ``onnx2torch``
would give a graph of folded convolutions without BatchNorm, which does not train like the network did.
"""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

import numpy as np
import torch
from torch import nn

from byogg.errors import WeightsError
from byogg.training.tiny_net import TinyDepthNet, TinyNetConfig

__all__ = ["tiny_from_onnx", "recipe_of", "net_config_of_recipe"]


def recipe_of(onnx_path: str | Path) -> dict[str, Any]:
    """The recipe written next to an exported ONNX file (``F.json`` for ``F.onnx``); its network shape is
    :func:`net_config_of_recipe`.

    Raises:
        WeightsError: no recipe, or not JSON.
    """
    path = Path(onnx_path).with_suffix(".json")
    if not path.is_file():
        raise WeightsError(f"{path}: recipe not found (`byogg train export` writes it next to the ONNX file)")
    try:
        recipe = json.loads(path.read_text())
    except json.JSONDecodeError as exc:
        raise WeightsError(f"{path}: not a JSON recipe ({exc.msg}, line {exc.lineno})") from None
    return recipe


def net_config_of_recipe(recipe: dict[str, Any], source: str | Path = "recipe") -> TinyNetConfig:
    """The :class:`TinyNetConfig` a recipe records (``config.model.params``).

    Raises:
        WeightsError: not a ``tiny`` recipe, or its parameters are not a network shape.
    """
    model = (recipe.get("config") or {}).get("model") or {}
    if model.get("name") != "tiny" or not isinstance(model.get("params"), dict):
        raise WeightsError(
            f"{source}: not a 'tiny' recipe (expected config.model.name 'tiny' and its params)"
        )
    try:
        return TinyNetConfig(**model["params"])
    except (TypeError, ValueError) as exc:
        raise WeightsError(f"{source}: bad tiny network params ({exc})") from None


def _onnx_convs(path: Path) -> list[tuple[np.ndarray, np.ndarray | None]]:
    """(weight, bias or None) of every Conv node, in graph order."""
    import onnx  # the torch extra's onnx package, needed only when importing
    from onnx import numpy_helper

    try:
        model = onnx.load(os.fspath(path))
    except Exception as exc:  # onnx raises DecodeError and others for a bad file
        raise WeightsError(f"{path}: not an ONNX file ({type(exc).__name__})") from None
    inits = {t.name: numpy_helper.to_array(t) for t in model.graph.initializer}
    convs = []
    for node in model.graph.node:
        if node.op_type != "Conv":
            continue
        names = list(node.input[1:])
        if not names or any(n not in inits for n in names if n):
            raise WeightsError(f"{path}: Conv node {node.name!r} has weights that are not initializers")
        w = inits[names[0]]
        b = inits[names[1]] if len(names) > 1 and names[1] else None
        convs.append((w, b))
    return convs


def _convs_in_forward_order(net: TinyDepthNet, size_wh: tuple[int, int]) -> list[nn.Conv2d]:
    order: list[nn.Conv2d] = []
    hooks = [
        m.register_forward_hook(lambda mod, _i, _o: order.append(mod))
        for m in net.modules()
        if isinstance(m, nn.Conv2d)
    ]
    w, h = size_wh
    try:
        with torch.no_grad():
            net.eval()(
                torch.zeros(1, 3, h, w), torch.tensor([[w, w, (w - 1) / 2, (h - 1) / 2]], dtype=torch.float32)
            )
    finally:
        for hk in hooks:
            hk.remove()
    return order


def _batchnorm_after(net: nn.Module) -> dict[nn.Conv2d, nn.BatchNorm2d]:
    """Each convolution that a BatchNorm follows in its ``nn.Sequential`` (the ``_cbr`` and block layout)."""
    pairs = {}
    for m in net.modules():
        if isinstance(m, nn.Sequential):
            kids = list(m.children())
            for a, b in zip(kids, kids[1:], strict=False):
                if isinstance(a, nn.Conv2d) and isinstance(b, nn.BatchNorm2d):
                    pairs[a] = b
    return pairs


def tiny_from_onnx(
    onnx_path: str | Path,
    images: torch.Tensor,
    intrinsics: torch.Tensor,
    net_cfg: TinyNetConfig | None = None,
    *,
    batch_size: int = 16,
) -> TinyDepthNet:
    """The torch network of an exported ``tiny`` ONNX file, BatchNorm unfolded on calibration images.

    Args:
        onnx_path: the ONNX file (``byogg train export``'s; the shipped ``tiny_depth.onnx``).
        images: (N, 3, H, W) float32 RGB in [0, 1] at the network's input size (a few hundred of the images it
            will be fine-tuned on).
        intrinsics: (N, 4) float32 ``fx fy cx cy`` of those images.
        net_cfg: the network's shape (None: read from the recipe next to the file, :func:`recipe_of`).
        batch_size: images per forward pass while measuring.

    Returns:
        The network in eval mode; it computes what the ONNX file computes.

    Raises:
        WeightsError: a missing or unreadable file, or convolutions that do not match the network's.
    """
    path = Path(onnx_path)
    if not path.is_file():
        raise WeightsError(f"{path}: ONNX weights file not found")
    if images.ndim != 4 or images.shape[1] != 3 or intrinsics.shape != (images.shape[0], 4):
        raise WeightsError(
            f"calibration: expected images (N, 3, H, W) and intrinsics (N, 4), got {tuple(images.shape)} and "
            f"{tuple(intrinsics.shape)}"
        )
    cfg = net_cfg or net_config_of_recipe(recipe_of(path), path.with_suffix(".json"))
    net = TinyDepthNet(cfg)
    h, w = images.shape[-2:]
    convs = _convs_in_forward_order(net, (int(w), int(h)))
    onnx_convs = _onnx_convs(path)
    if len(onnx_convs) != len(convs):
        raise WeightsError(f"{path}: {len(onnx_convs)} convolutions, the network {cfg} has {len(convs)}")
    bns = _batchnorm_after(net)
    folded_bias: dict[nn.Conv2d, torch.Tensor] = {}
    with torch.no_grad():
        for k, (conv, (w_np, b_np)) in enumerate(zip(convs, onnx_convs, strict=True)):
            if tuple(w_np.shape) != tuple(conv.weight.shape):
                raise WeightsError(
                    f"{path}: convolution {k} has weights {list(w_np.shape)}, the network's are "
                    f"{list(conv.weight.shape)}"
                )
            conv.weight.copy_(torch.from_numpy(np.array(w_np, dtype=np.float32)))
            bias = (
                torch.from_numpy(np.array(b_np, dtype=np.float32))
                if b_np is not None
                else torch.zeros(w_np.shape[0])
            )
            if conv in bns:  # BatchNorm as the identity plus the folded bias for the measuring pass
                bn = bns[conv]
                bn.running_mean.zero_()
                bn.running_var.fill_(1.0 - bn.eps)
                bn.weight.fill_(1.0)
                bn.bias.copy_(bias)
                folded_bias[conv] = bias
            elif conv.bias is not None:
                conv.bias.copy_(bias)
            elif b_np is not None and np.any(b_np):
                raise WeightsError(f"{path}: convolution {k} has a bias the network's has not")
        stats = _output_stats(net, list(folded_bias), images, intrinsics, batch_size)
        for conv, (mean, std) in stats.items():
            bn = bns[conv]
            s = torch.where(std > 1e-6, std, torch.ones_like(std))  # a constant channel keeps its scale
            var = (std / s) ** 2
            conv.weight.div_(s.view(-1, 1, 1, 1))
            bn.running_mean.copy_(mean / s)
            bn.running_var.copy_(var)
            bn.weight.copy_(s * (var + bn.eps).sqrt())
            bn.bias.copy_(mean + folded_bias[conv])
    return net.eval()


def _output_stats(
    net: TinyDepthNet, convs: list[nn.Conv2d], images: torch.Tensor, intrinsics: torch.Tensor, batch_size: int
) -> dict[nn.Conv2d, tuple[torch.Tensor, torch.Tensor]]:
    """Per-channel mean and standard deviation of each convolution's output over all pixels of the images."""
    sums: dict[nn.Module, list[torch.Tensor]] = {}  # per convolution: sum, sum of squares, pixel count

    def hook(mod: nn.Module, _inp: Any, out: torch.Tensor) -> None:
        y = out.double()
        parts = [y.sum(dim=(0, 2, 3)), (y * y).sum(dim=(0, 2, 3)), torch.tensor(y.numel() / y.shape[1])]
        sums[mod] = [a + b for a, b in zip(sums[mod], parts, strict=True)] if mod in sums else parts

    hooks = [c.register_forward_hook(hook) for c in convs]
    try:
        net.eval()
        for s in range(0, images.shape[0], batch_size):
            net(images[s : s + batch_size], intrinsics[s : s + batch_size])
    finally:
        for hk in hooks:
            hk.remove()
    out = {}
    for c, (s1, s2, n) in sums.items():
        mean = s1 / n
        var = (s2 / n - mean * mean).clamp_min(0.0)
        out[c] = (mean.float(), var.sqrt().float())
    return out
