"""Checkpoint layouts of the learned depth models, and strict loading with one-line errors.

Layouts:

* BYOGG authors (``dinov2_dpt``): ``torch.load(f)["model.state_dict"]`` (also accepted:
  ``{"model": {"state_dict": ...}}``, ``{"state_dict": ...}``, a bare state dict) holding the whole
  depther: ``backbone.*`` (DINOv2 with a 16x16 patch kernel) and ``decode_head.*``.
* Depth-Anything V2 (``depth_anything_v2``): a flat state dict ``pretrained.*`` + ``depth_head.*``;
  the ``transformers`` (``-hf``) layout is converted by :func:`hf_depth_anything_to_official`.
* DINOv2 backbone alone (to initialise training): the hub ``dinov2_vit*14[_reg4]_pretrain.pth``,
  timm's ``vit_*_patch14[_reg4]_dinov2`` state dict, or the encoder inside one of the above.

Loading is always ``load_state_dict(strict=True)``, after our own comparison of key sets and shapes
so that a mismatch is one :class:`~byogg.errors.WeightsError` line naming the file, the counts,
the first keys and the expected layout. Reading the weights file happens when a component is
created (its factory), never in ``predict``. Needs torch.
"""

from __future__ import annotations

import re
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from byogg.errors import WeightsError, check_weights_layout, require_package

__all__ = [
    "DINOV2_DPT_LAYOUT",
    "DINOV2_DPT_SOURCE",
    "DEPTH_ANYTHING_V2_LAYOUT",
    "DEPTH_ANYTHING_V2_SOURCE",
    "DINOV2_BACKBONE_LAYOUT",
    "DINOV2_BACKBONE_SOURCE",
    "check_weights_file",
    "read_checkpoint",
    "unwrap_state_dict",
    "load_strict",
    "load_dinov2_dpt_weights",
    "load_depth_anything_v2_weights",
    "load_dinov2_backbone_weights",
    "dinov2_dpt_checkpoint_dict",
    "hf_depth_anything_to_official",
    "timm_to_dinov2",
]

DINOV2_DPT_LAYOUT = (
    "the BYOGG authors' layout: {'model.state_dict': {backbone.* (DINOv2, patch_embed.proj.weight (D, 3, 16, 16)), "
    "decode_head.* (DINOv2 DPT head)}}"
)
DINOV2_DPT_SOURCE = (
    "the authors' weights.zip (github.com/hsp-iit/byogg README) -> "
    "weights/depth/ckpts/best_bbsmall_semisphere_free_encoder_rand_decoder.pt"
)
DEPTH_ANYTHING_V2_LAYOUT = (
    "a flat Depth-Anything V2 state dict with pretrained.* (DINOv2 encoder) and depth_head.* (DPT head), "
    "or the transformers '-hf' layout"
)
DEPTH_ANYTHING_V2_SOURCE = (
    "huggingface.co/depth-anything/Depth-Anything-V2-{Small,Base,Large} (depth_anything_v2_vit{s,b,l}.pth); "
    "metric: depth-anything/Depth-Anything-V2-Metric-{Hypersim,VKITTI}-{Small,Base,Large}"
)
DINOV2_BACKBONE_LAYOUT = (
    "a DINOv2 backbone (cls_token, pos_embed, patch_embed.proj, blocks.*, norm[, mask_token, register_tokens]), "
    "timm's vit_*_dinov2, or a checkpoint holding it under pretrained. or backbone."
)
DINOV2_BACKBONE_SOURCE = "https://dl.fbaipublicfiles.com/dinov2/dinov2_vits14/dinov2_vits14_pretrain.pth (vitb14, vitl14, vitg14, *_reg4)"



def _torch():
    return require_package("torch", "torch")


def check_weights_file(path: str | Path, *, layout: str, source: str) -> Path:
    """``path`` as a Path if it is an existing file.

    Raises:
        WeightsError: naming the file, the expected layout and where official weights come from.
    """
    p = Path(path)
    if not str(path) or not p.is_file():
        raise WeightsError(
            f"weights file not found: {str(path) or '(none given)'}; expected {layout}; official weights: {source}"
        )
    return p


def read_checkpoint(path: str | Path, *, layout: str, source: str) -> Any:
    """Read a ``.pth``/``.pt`` (``torch.load``, tensors only) or ``.safetensors`` file on the CPU.

    Raises:
        WeightsError: the file is missing (naming the layout and where official weights come from)
            or cannot be read.
    """
    p = check_weights_file(path, layout=layout, source=source)
    try:
        if p.suffix == ".safetensors":
            st = require_package("safetensors.torch", "torch")
            return st.load_file(str(p), device="cpu")
        return _torch().load(str(p), map_location="cpu", weights_only=True)
    except WeightsError:
        raise
    except Exception as exc:  # unpickling and format errors of every kind
        msg = str(exc).strip().splitlines()[0][:160] if str(exc).strip() else type(exc).__name__
        raise WeightsError(
            f"{p}: cannot be read as a checkpoint ({type(exc).__name__}: {msg}); expected {layout}"
        ) from exc


def _is_state_dict(obj: Any) -> bool:
    torch = _torch()
    return (
        isinstance(obj, Mapping) and len(obj) > 0 and all(isinstance(v, torch.Tensor) for v in obj.values())
    )


def unwrap_state_dict(obj: Any, *, path: str | Path, layout: str) -> dict[str, Any]:
    """The state dict inside a checkpoint object.

    Tries, in order: the object itself, ``obj["model.state_dict"]`` (the authors),
    ``obj["state_dict"]``, ``obj["model"]`` and ``obj["model"]["state_dict"]``, ``obj["module"]``.

    Raises:
        WeightsError: none of these is a mapping of names to tensors.
    """
    if _is_state_dict(obj):
        return dict(obj)
    if isinstance(obj, Mapping):
        for key in ("model.state_dict", "state_dict", "model", "module"):
            inner = obj.get(key)
            if _is_state_dict(inner):
                return dict(inner)
            if isinstance(inner, Mapping) and _is_state_dict(inner.get("state_dict")):
                return dict(inner["state_dict"])
        top = ", ".join(sorted(map(str, obj))[:5])
        raise WeightsError(f"{path}: no state dict found (top-level keys: {top}); expected {layout}")
    raise WeightsError(f"{path}: expected a dict of tensors, got {type(obj).__name__}; expected {layout}")


def load_strict(
    module: Any, state_dict: Mapping[str, Any], *, path: str | Path, layout: str, what: str
) -> None:
    """``module.load_state_dict(state_dict, strict=True)``, with a one-line error on any mismatch.

    Raises:
        WeightsError: missing keys, unexpected keys or shape mismatches, with counts and the first keys.
    """
    own = module.state_dict()
    check_weights_layout({k: tuple(v.shape) for k, v in state_dict.items()}, {k: tuple(v.shape) for k, v in own.items()},
                         path=path, what=what, hint=f"expected {layout}")
    module.load_state_dict(state_dict, strict=True)


# --------------------------------------------------------------------------------------------------
# key conversions


def timm_to_dinov2(
    sd: Mapping[str, Any], *, swiglu: bool = False, mask_token_dim: int | None = None
) -> dict[str, Any]:
    """timm ``vit_*_dinov2`` state dict -> official DINOv2 names (inverse of timm's conversion).

    ``reg_token`` -> ``register_tokens``; for register models timm folds the class position into
    ``cls_token`` and keeps only patch positions, so the class row of ``pos_embed`` is set to 0
    (the sum, which is all the network sees, is unchanged). For ViT-g ``mlp.fc1/fc2`` -> ``mlp.w12/w3``.
    timm has no ``mask_token`` (only used by masked pre-training); a zero one of width
    ``mask_token_dim`` is added when given.
    """
    torch = _torch()
    out: dict[str, Any] = {}
    for k, v in sd.items():
        if k == "reg_token":
            out["register_tokens"] = v
        elif swiglu and re.match(r"blocks\.\d+\.mlp\.fc[12]\.", k):
            out[k.replace("mlp.fc1.", "mlp.w12.").replace("mlp.fc2.", "mlp.w3.")] = v
        else:
            out[k] = v
    if "reg_token" in sd and "pos_embed" in sd:
        pe = sd["pos_embed"]
        out["pos_embed"] = torch.cat((torch.zeros_like(pe[:, :1]), pe), dim=1)
    if mask_token_dim is not None and "mask_token" not in out:
        out["mask_token"] = torch.zeros(1, mask_token_dim)
    return out


_HF_RULES: list[tuple[str, str]] = [
    (r"backbone\.embeddings\.cls_token$", "pretrained.cls_token"),
    (r"backbone\.embeddings\.mask_token$", "pretrained.mask_token"),
    (r"backbone\.embeddings\.position_embeddings$", "pretrained.pos_embed"),
    (r"backbone\.embeddings\.patch_embeddings\.projection\.", "pretrained.patch_embed.proj."),
    (
        r"backbone\.encoder\.layer\.(\d+)\.attention\.(?:output\.dense|o_proj)\.",
        r"pretrained.blocks.\1.attn.proj.",
    ),
    (r"backbone\.encoder\.layer\.(\d+)\.layer_scale(\d)\.lambda1$", r"pretrained.blocks.\1.ls\2.gamma"),
    (r"backbone\.encoder\.layer\.(\d+)\.mlp\.weights_in\.", r"pretrained.blocks.\1.mlp.w12."),
    (r"backbone\.encoder\.layer\.(\d+)\.mlp\.weights_out\.", r"pretrained.blocks.\1.mlp.w3."),
    (r"backbone\.encoder\.layer\.(\d+)\.(norm1|norm2|mlp\.fc1|mlp\.fc2)\.", r"pretrained.blocks.\1.\2."),
    (r"backbone\.layernorm\.", "pretrained.norm."),
    (r"neck\.reassemble_stage\.layers\.(\d+)\.projection\.", r"depth_head.projects.\1."),
    (r"neck\.reassemble_stage\.layers\.(\d+)\.resize\.", r"depth_head.resize_layers.\1."),
    (r"head\.conv1\.", "depth_head.scratch.output_conv1."),
    (r"head\.conv2\.", "depth_head.scratch.output_conv2.0."),
    (r"head\.conv3\.", "depth_head.scratch.output_conv2.2."),
]


_HF_QKV = r"backbone\.encoder\.layer\.(\d+)\.attention\.(?:attention\.)?(query|key|value|q_proj|k_proj|v_proj)\.(weight|bias)$"


def hf_depth_anything_to_official(sd: Mapping[str, Any]) -> dict[str, Any]:
    """``transformers`` ``DepthAnythingForDepthEstimation`` state dict -> official Depth-Anything V2 names.

    Separate ``attention.attention.{query,key,value}`` (``attention.{q,k,v}_proj`` in transformers >= 5)
    are stacked into ``attn.qkv`` (q, k, v order); ``attention.output.dense`` / ``o_proj`` -> ``attn.proj``;
    ``neck.convs.{i}`` -> ``scratch.layer{i+1}_rn``; fusion layer ``j`` (deepest first) ->
    ``scratch.refinenet{4-j}`` (``projection`` -> ``out_conv``, ``residual_layer{a}.convolution{b}``
    -> ``resConfUnit{a}.conv{b}``). Keys it does not know are passed through unchanged (a strict
    load then reports them).
    """
    torch = _torch()
    out: dict[str, Any] = {}
    qkv: dict[tuple[str, str], dict[str, tuple[str, Any]]] = {}
    for k, v in sd.items():
        m = re.match(_HF_QKV, k)
        if m:
            qkv.setdefault((m.group(1), m.group(3)), {})[m.group(2)[0]] = (k, v)
            continue
        m = re.match(r"neck\.convs\.(\d+)\.(.+)$", k)
        if m:
            out[f"depth_head.scratch.layer{int(m.group(1)) + 1}_rn.{m.group(2)}"] = v
            continue
        m = re.match(r"neck\.fusion_stage\.layers\.(\d+)\.(.+)$", k)
        if m:
            rest = m.group(2)
            rest = re.sub(r"^projection\.", "out_conv.", rest)
            rest = re.sub(r"^residual_layer(\d)\.convolution(\d)\.", r"resConfUnit\1.conv\2.", rest)
            out[f"depth_head.scratch.refinenet{4 - int(m.group(1))}.{rest}"] = v
            continue
        for pat, rep in _HF_RULES:
            if re.match(pat, k):
                k = re.sub(pat, rep, k, count=1)
                break
        out[k] = v
    for (layer, kind), parts in qkv.items():
        if set(parts) == {"q", "k", "v"}:
            out[f"pretrained.blocks.{layer}.attn.qkv.{kind}"] = torch.cat([parts[c][1] for c in "qkv"], 0)
        else:  # incomplete: leave them under their own names for the strict load to report
            out.update(dict(parts.values()))
    return out


# --------------------------------------------------------------------------------------------------
# loaders


def load_dinov2_dpt_weights(net: Any, path: str | Path) -> None:
    """Load the authors' checkpoint into a :class:`~byogg.depth.nets.Dinov2DPTNet` (strict).

    Raises:
        WeightsError: missing file, unreadable file, or a different layout.
    """
    obj = read_checkpoint(path, layout=DINOV2_DPT_LAYOUT, source=DINOV2_DPT_SOURCE)
    sd = unwrap_state_dict(obj, path=path, layout=DINOV2_DPT_LAYOUT)
    load_strict(net, sd, path=path, layout=DINOV2_DPT_LAYOUT, what="the dinov2_dpt network")


def dinov2_dpt_checkpoint_dict(net: Any, **extra: Any) -> dict[str, Any]:
    """The authors' checkpoint layout for ``net``: ``{"model.state_dict": net.state_dict(), **extra}``."""
    return {"model.state_dict": net.state_dict(), **extra}


def load_depth_anything_v2_weights(net: Any, path: str | Path) -> None:
    """Load an official (or ``-hf``) Depth-Anything V2 checkpoint into a ``DepthAnythingV2Net`` (strict).

    Raises:
        WeightsError: missing file, unreadable file, or a different layout.
    """
    obj = read_checkpoint(path, layout=DEPTH_ANYTHING_V2_LAYOUT, source=DEPTH_ANYTHING_V2_SOURCE)
    sd = unwrap_state_dict(obj, path=path, layout=DEPTH_ANYTHING_V2_LAYOUT)
    if any(k.startswith("backbone.embeddings.") for k in sd):
        sd = hf_depth_anything_to_official(sd)
    load_strict(net, sd, path=path, layout=DEPTH_ANYTHING_V2_LAYOUT, what="the depth_anything_v2 network")


def load_dinov2_backbone_weights(vit: Any, path: str | Path) -> None:
    """Initialise a :class:`~byogg.depth.vit.DinoVisionTransformer` from a backbone checkpoint (strict).

    Accepts the DINOv2 hub file, a timm ``vit_*_dinov2`` state dict, or the encoder inside a
    Depth-Anything (``pretrained.*``) or BYOGG (``backbone.*``) checkpoint (the authors initialise
    their encoder from Depth-Anything's). A 14x14 patch kernel is resampled to the model's patch
    size with :func:`~byogg.depth.vit.resample_patch_embed` (the authors' 14 -> 16).

    Raises:
        WeightsError: missing file, unreadable file, or a different layout.
    """
    from byogg.depth.vit import SwiGLUFFN, resample_patch_embed  # imports torch (as the caller does)

    obj = read_checkpoint(path, layout=DINOV2_BACKBONE_LAYOUT, source=DINOV2_BACKBONE_SOURCE)
    sd = unwrap_state_dict(obj, path=path, layout=DINOV2_BACKBONE_LAYOUT)
    for prefix in ("pretrained.", "backbone."):
        if any(k.startswith(prefix) for k in sd):
            sd = {k[len(prefix) :]: v for k, v in sd.items() if k.startswith(prefix)}
            break
    if "reg_token" in sd or "mask_token" not in sd:
        swiglu = isinstance(vit.blocks[0].mlp, SwiGLUFFN) if len(vit.blocks) else False
        sd = timm_to_dinov2(sd, swiglu=swiglu, mask_token_dim=vit.embed_dim)
    w = sd.get("patch_embed.proj.weight")
    if w is not None and w.ndim == 4 and w.shape[-1] != vit.patch_size:
        sd["patch_embed.proj.weight"] = resample_patch_embed(w, vit.patch_size)
    load_strict(vit, sd, path=path, layout=DINOV2_BACKBONE_LAYOUT, what="the DINOv2 backbone")
