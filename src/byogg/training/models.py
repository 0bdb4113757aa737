"""Building the trainable networks and loading partial checkpoints into ``backbone`` / ``decode_head``.

Every trainable network is an ``nn.Module`` with a ``backbone`` (encoder) and a ``decode_head``
(decoder) attribute (the authors' DepthEncoderDecoder layout), and a forward
``(image (N, 3, H, W) in [0, 1], intrinsics (N, 4)) -> depth (N, 1, H, W) metres``; models whose own
forward takes only the image (``dinov2_dpt``: :class:`byogg.depth.nets.Dinov2DPTNet`, input sides multiples
of its patch size) are wrapped by :class:`ImageOnlyAdapter`, which keeps the authors' key layout.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import torch
from torch import nn
from torch.torch_version import TorchVersion

from byogg.depth.checkpoints import load_strict, unwrap_state_dict
from byogg.depth.dinov2_dpt import AUTHORS_MEAN_255, AUTHORS_STD_255
from byogg.depth.nets import Dinov2DPTNet
from byogg.errors import ConfigError, WeightsError
from byogg.training.config import ModelSpec
from byogg.training.tiny_net import TinyDepthNet, TinyNetConfig

__all__ = ["build_model", "load_part", "read_state_dict", "load_checkpoint", "ImageOnlyAdapter"]


class ImageOnlyAdapter(nn.Module):
    """Gives an image-only depth network ``net(x, **kwargs) -> depth`` the trainer's ``(image, intrinsics)`` forward.

    Only the network's ``backbone`` and ``decode_head`` are registered here, so the state-dict keys are
    ``backbone.*`` / ``decode_head.*`` (the authors' checkpoint layout); ``normalise`` turns the [0, 1]
    image into what the network expects; ``forward_kwargs`` go to the network's forward.
    """

    def __init__(self, net: nn.Module, normalise: nn.Module, **forward_kwargs: Any) -> None:
        super().__init__()
        object.__setattr__(self, "_net", net)  # not registered: its parameters live in the two parts below
        self.backbone = net.backbone
        self.decode_head = net.decode_head
        self.normalise = normalise
        self.forward_kwargs = forward_kwargs

    def forward(self, image: torch.Tensor, intrinsics: torch.Tensor) -> torch.Tensor:  # noqa: ARG002
        y = self._net(self.normalise(image), **self.forward_kwargs)
        return y if y.ndim == 4 else y.unsqueeze(1)


class _Normalise255(nn.Module):
    """[0, 1] RGB -> (255 x - mean) / std with 0-255 statistics (the authors' DINOv2 transform)."""

    def __init__(self, mean: tuple[float, ...], std: tuple[float, ...]) -> None:
        super().__init__()
        self.register_buffer("mean", torch.tensor(mean).view(1, 3, 1, 1), persistent=False)
        self.register_buffer("std", torch.tensor(std).view(1, 3, 1, 1), persistent=False)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return (255.0 * x - self.mean) / self.std


_DINOV2_DPT_PARAMS = (
    "encoder",
    "num_register_tokens",
    "patch_size",
    "min_depth_m",
    "max_depth_m",
    "final_norm",
    "out_indices",
    "depth",
)


def _build_dinov2_dpt(params: dict[str, Any]) -> nn.Module:
    unknown = sorted(set(params) - set(_DINOV2_DPT_PARAMS))
    if unknown:
        raise ConfigError(
            f"model.params: unknown key(s) {unknown} for dinov2_dpt; valid: {sorted(_DINOV2_DPT_PARAMS)}"
        )
    p = dict(params)
    net = Dinov2DPTNet(
        p.pop("encoder", "vits"),
        num_register_tokens=int(p.pop("num_register_tokens", 0)),
        patch_size=int(p.pop("patch_size", 16)),
        min_depth=float(p.pop("min_depth_m", 0.0)),
        max_depth=float(p.pop("max_depth_m", 2.0)),
        final_norm=bool(p.pop("final_norm", False)),
        out_indices=p.pop("out_indices", None),
        depth=p.pop("depth", None),
    )
    norm = _Normalise255(tuple(float(v) for v in AUTHORS_MEAN_255), tuple(float(v) for v in AUTHORS_STD_255))
    return ImageOnlyAdapter(net, norm, clamp=False)  # the authors' losses see the unclamped head output


def build_model(spec: ModelSpec) -> tuple[nn.Module, dict[str, Any]]:
    """The network of ``spec`` (initialised as it asks) and the plain-data description to store with it.

    Raises:
        ConfigError: bad ``params``. WeightsError: a checkpoint that does not fit.
    """
    if spec.name == "tiny":
        try:
            cfg = TinyNetConfig(**spec.params)
        except TypeError as exc:
            raise ConfigError(f"model.params: {exc}") from None
        model: nn.Module = TinyDepthNet(cfg)
        desc = {"name": "tiny", "params": cfg.to_dict()}
    else:
        model = _build_dinov2_dpt(spec.params)
        desc = {"name": "dinov2_dpt", "params": dict(spec.params)}
    if spec.encoder_checkpoint:
        load_part(
            model.backbone, read_state_dict(spec.encoder_checkpoint), "backbone", spec.encoder_checkpoint
        )
    if spec.decoder == "checkpoint":
        load_part(
            model.decode_head,
            read_state_dict(spec.decoder_checkpoint),
            "decode_head",
            spec.decoder_checkpoint,
        )
    return model, desc


_LAYOUT = "a byogg training checkpoint ('model': backbone.* / decode_head.*) or the authors' ('model.state_dict')"


def load_checkpoint(path: str | Path) -> Any:
    """``torch.load`` in weights-only mode (tensors and plain data; torch's version string allowed), on the CPU."""
    with torch.serialization.safe_globals([TorchVersion]):
        return torch.load(path, map_location="cpu", weights_only=True)


def read_state_dict(path: str | Path) -> dict[str, torch.Tensor]:
    """The state dict in a checkpoint: ours (``{"model": ...}``), the authors' (``{"model.state_dict": ...}``) or a bare one.

    Raises:
        WeightsError: missing or unreadable file, or no state dict inside.
    """
    path = Path(path)
    if not path.is_file():
        raise WeightsError(f"{path}: checkpoint file not found")
    try:
        obj = load_checkpoint(path)
    except Exception as exc:  # torch raises several types for a bad file
        raise WeightsError(
            f"{path}: not a readable torch checkpoint ({str(exc).splitlines()[0] if str(exc) else type(exc).__name__})"
        ) from None
    return unwrap_state_dict(obj, path=path, layout=_LAYOUT)


def load_part(module: nn.Module, state: dict[str, torch.Tensor], prefix: str, source: str | Path) -> None:
    """Load the ``prefix.*`` entries of ``state`` into ``module`` strictly.

    Raises:
        WeightsError: naming the missing and unexpected keys (first few) or a shape mismatch.
    """
    sub = {k[len(prefix) + 1 :]: v for k, v in state.items() if k.startswith(prefix + ".")}
    if not sub:
        raise WeightsError(f"{source}: no '{prefix}.*' weights in the checkpoint")
    load_strict(module, sub, path=source, layout=_LAYOUT, what=f"'{prefix}'")
