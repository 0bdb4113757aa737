"""DINOv2 vision transformer (S/B/L/g, with or without register tokens) in plain PyTorch.

Parameter names are those of the official DINOv2 hub models (``torch.hub`` ``dinov2_vit*14``
and ``*_reg``), which are also the names inside Depth-Anything V2 checkpoints (under
``pretrained.``) and the authors' BYOGG checkpoint (under ``backbone.``)::

    cls_token (1, 1, D)   pos_embed (1, 1 + 37*37, D)   register_tokens (1, R, D)   mask_token (1, D)
    patch_embed.proj.{weight (D, 3, p, p), bias}
    blocks.{i}.{norm1, attn.qkv, attn.proj, ls1.gamma, norm2, mlp.fc1, mlp.fc2, ls2.gamma}   (mlp.w12/w3 for ViT-g)
    norm

timm's ``vit_*_patch14_dinov2`` uses the same names except: no ``mask_token``, ``reg_token`` for
``register_tokens``, and for the register models the class position is folded into
``cls_token`` (see :func:`byogg.depth.checkpoints.timm_to_dinov2`).

Position embeddings are interpolated exactly as DINOv2 does it (``interpolate_pos_encoding``):
bicubic on the 37x37 grid with ``scale_factor = (h + offset) / 37, (w + offset) / 37`` and
``antialias`` off, ``offset = 0.1`` for the models without registers; the register models use
``offset = 0`` (then an output *size*) with ``antialias`` on. timm always resamples to a size
with antialias, so it matches DINOv2 only for the register models (and at 518x518, where
nothing is interpolated).

Importing this module needs torch (``pip install 'byogg[torch]'``).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

from byogg.depth.vit_archs import PRETRAIN_GRID, VIT_ARCHS
from byogg.errors import ConfigError, ShapeError, require_package
from byogg.validate import check_int, check_one_of

torch = require_package("torch", "torch")
from torch import nn  # noqa: E402
from torch.nn import functional as F  # noqa: E402

__all__ = [
    "DinoVisionTransformer",
    "build_dinov2_vit",
    "resample_patch_embed",
    "dinov2_interpolate_pos_embed",
]


class LayerScale(nn.Module):
    """Per-channel scale ``gamma`` (D,) on a residual branch."""

    def __init__(self, dim: int, init_values: float = 1.0) -> None:
        super().__init__()
        self.gamma = nn.Parameter(init_values * torch.ones(dim))

    def forward(self, x):
        return x * self.gamma


class Attention(nn.Module):
    """Multi-head self-attention with a fused ``qkv`` projection (q, k, v stacked in that order)."""

    def __init__(self, dim: int, num_heads: int) -> None:
        super().__init__()
        self.num_heads = num_heads
        self.qkv = nn.Linear(dim, 3 * dim, bias=True)
        self.proj = nn.Linear(dim, dim, bias=True)

    def forward(self, x):
        B, N, C = x.shape
        qkv = self.qkv(x).reshape(B, N, 3, self.num_heads, C // self.num_heads).permute(2, 0, 3, 1, 4)
        x = F.scaled_dot_product_attention(qkv[0], qkv[1], qkv[2])
        return self.proj(x.transpose(1, 2).reshape(B, N, C))


class Mlp(nn.Module):
    """fc1 (D -> 4D), exact GELU, fc2 (4D -> D)."""

    def __init__(self, dim: int, hidden: int) -> None:
        super().__init__()
        self.fc1 = nn.Linear(dim, hidden)
        self.act = nn.GELU()
        self.fc2 = nn.Linear(hidden, dim)

    def forward(self, x):
        return self.fc2(self.act(self.fc1(x)))


class SwiGLUFFN(nn.Module):
    """DINOv2's fused SwiGLU (ViT-g): ``w12`` (D -> 2H), ``silu(x1) * x2``, ``w3`` (H -> D).

    The hidden width is DINOv2's ``(int(4 D * 2 / 3) + 7) // 8 * 8`` (4096 for D = 1536).
    """

    def __init__(self, dim: int, hidden: int) -> None:
        super().__init__()
        hidden = (int(hidden * 2 / 3) + 7) // 8 * 8
        self.w12 = nn.Linear(dim, 2 * hidden)
        self.w3 = nn.Linear(hidden, dim)

    def forward(self, x):
        x1, x2 = self.w12(x).chunk(2, dim=-1)
        return self.w3(F.silu(x1) * x2)


class Block(nn.Module):
    """Pre-norm transformer block with LayerScale: ``x + ls1(attn(norm1 x))``, ``x + ls2(mlp(norm2 x))``."""

    def __init__(self, dim: int, num_heads: int, ffn: str = "mlp", init_values: float = 1.0) -> None:
        super().__init__()
        self.norm1 = nn.LayerNorm(dim, eps=1e-6)
        self.attn = Attention(dim, num_heads)
        self.ls1 = LayerScale(dim, init_values)
        self.norm2 = nn.LayerNorm(dim, eps=1e-6)
        self.mlp = SwiGLUFFN(dim, 4 * dim) if ffn == "swiglu" else Mlp(dim, 4 * dim)
        self.ls2 = LayerScale(dim, init_values)

    def forward(self, x):
        x = x + self.ls1(self.attn(self.norm1(x)))
        return x + self.ls2(self.mlp(self.norm2(x)))


class PatchEmbed(nn.Module):
    """Non-overlapping ``p x p`` patches -> tokens: (B, 3, H, W) -> (B, H/p * W/p, D), row-major."""

    def __init__(self, patch_size: int, embed_dim: int) -> None:
        super().__init__()
        self.patch_size = patch_size
        self.proj = nn.Conv2d(3, embed_dim, kernel_size=patch_size, stride=patch_size)

    def forward(self, x):
        return self.proj(x).flatten(2).transpose(1, 2)


def dinov2_interpolate_pos_embed(
    pos_embed, h_tokens: int, w_tokens: int, *, offset: float = 0.1, antialias: bool = False
):
    """DINOv2's position-embedding interpolation to a ``h_tokens x w_tokens`` patch grid.

    Args:
        pos_embed: (1, 1 + M*M, D) class position then the M x M grid, row-major.
        h_tokens, w_tokens: patch grid of the input (H / p, W / p).
        offset: DINOv2's ``interpolate_offset`` (0.1 without registers, 0 with them). With
            ``offset > 0`` the bicubic resampling uses ``scale_factor = ((h + offset) / M, (w + offset) / M)``;
            with 0 it resamples to the output size.
        antialias: DINOv2's ``interpolate_antialias`` (False without registers, True with them).

    Returns:
        (1, 1 + h*w, D) in ``pos_embed``'s dtype. The input itself when the grid is already M x M.
    """
    n = pos_embed.shape[1] - 1
    m = int(math.sqrt(n))
    if m * m != n:
        raise ShapeError(
            f"pos_embed: expected 1 + M*M rows, got {pos_embed.shape[1]}", actual=tuple(pos_embed.shape)
        )
    if h_tokens == m and w_tokens == m:
        return pos_embed
    dtype = pos_embed.dtype
    pe = pos_embed.float()
    grid = pe[:, 1:].reshape(1, m, m, -1).permute(0, 3, 1, 2)
    if offset:
        kw = {"scale_factor": ((h_tokens + offset) / m, (w_tokens + offset) / m)}
    else:
        kw = {"size": (h_tokens, w_tokens)}
    grid = F.interpolate(grid, mode="bicubic", antialias=antialias, **kw)
    if grid.shape[-2:] != (h_tokens, w_tokens):  # pragma: no cover - guards the scale-factor rounding
        raise ShapeError(
            f"pos_embed interpolation gave {tuple(grid.shape[-2:])}, expected {(h_tokens, w_tokens)}"
        )
    grid = grid.permute(0, 2, 3, 1).reshape(1, h_tokens * w_tokens, -1)
    return torch.cat((pe[:, :1], grid), dim=1).to(dtype)


def resample_patch_embed(weight, patch_size: int):
    """Resize a patch-embedding kernel as the BYOGG authors do for their 16-pixel patches.

    ``build_dinov2_backbone`` (mde/utils.py) resizes the 14x14 DINOv2 kernel with bicubic
    ``F.interpolate(weight, (16, 16), align_corners=False)`` (no antialias, no rescaling of the
    values); the position embeddings are left as the 37x37 grid and interpolated at run time.

    Args:
        weight: (D, 3, p0, p0) kernel.
        patch_size: new side p.

    Returns:
        (D, 3, p, p) kernel (the input when p == p0).
    """
    if weight.shape[-1] == patch_size and weight.shape[-2] == patch_size:
        return weight
    return F.interpolate(weight.float(), (patch_size, patch_size), mode="bicubic", align_corners=False).to(
        weight.dtype
    )


class DinoVisionTransformer(nn.Module):
    """DINOv2 ViT (official parameter names; see the module docstring).

    Args:
        embed_dim, depth, num_heads: encoder size.
        patch_size: 14 (DINOv2) or 16 (the BYOGG authors' resampled patch embedding).
        num_register_tokens: 0 or 4.
        ffn: "mlp" or "swiglu".
        init_values: LayerScale initial value (1.0 in the hub models).
        pos_grid: side of the stored position grid (37 for every DINOv2 checkpoint).
        interpolate_offset, interpolate_antialias: DINOv2's position interpolation settings;
            ``None`` = the hub defaults (0.1 / False without registers, 0.0 / True with them).
    """

    def __init__(
        self,
        *,
        embed_dim: int = 384,
        depth: int = 12,
        num_heads: int = 6,
        patch_size: int = 14,
        num_register_tokens: int = 0,
        ffn: str = "mlp",
        init_values: float = 1.0,
        pos_grid: int = PRETRAIN_GRID,
        interpolate_offset: float | None = None,
        interpolate_antialias: bool | None = None,
    ) -> None:
        super().__init__()
        check_one_of("vit.ffn", ffn, ("mlp", "swiglu"))
        check_int("vit.num_register_tokens", num_register_tokens, min_value=0)
        self.embed_dim = self.num_features = embed_dim
        self.patch_size = patch_size
        self.num_register_tokens = num_register_tokens
        self.interpolate_offset = (
            (0.0 if num_register_tokens else 0.1) if interpolate_offset is None else interpolate_offset
        )
        self.interpolate_antialias = (
            bool(num_register_tokens) if interpolate_antialias is None else interpolate_antialias
        )
        self.patch_embed = PatchEmbed(patch_size, embed_dim)
        self.cls_token = nn.Parameter(torch.zeros(1, 1, embed_dim))
        self.pos_embed = nn.Parameter(torch.zeros(1, 1 + pos_grid * pos_grid, embed_dim))
        self.register_tokens = (
            nn.Parameter(torch.zeros(1, num_register_tokens, embed_dim)) if num_register_tokens else None
        )
        self.blocks = nn.ModuleList([Block(embed_dim, num_heads, ffn, init_values) for _ in range(depth)])
        self.norm = nn.LayerNorm(embed_dim, eps=1e-6)
        self.mask_token = nn.Parameter(torch.zeros(1, embed_dim))
        self.init_weights()

    def init_weights(self) -> None:
        """DINOv2's initialisation (timm ViT scheme): truncated normal 0.02 for positions and linears."""
        nn.init.trunc_normal_(self.pos_embed, std=0.02)
        nn.init.normal_(self.cls_token, std=1e-6)
        if self.register_tokens is not None:
            nn.init.normal_(self.register_tokens, std=1e-6)
        for m in self.modules():
            if isinstance(m, nn.Linear):
                nn.init.trunc_normal_(m.weight, std=0.02)
                nn.init.zeros_(m.bias)

    def interpolate_pos_encoding(self, h_tokens: int, w_tokens: int):
        """Position embeddings (1, 1 + h*w, D) for a ``h_tokens x w_tokens`` grid (DINOv2's rule)."""
        return dinov2_interpolate_pos_embed(
            self.pos_embed,
            h_tokens,
            w_tokens,
            offset=self.interpolate_offset,
            antialias=self.interpolate_antialias,
        )

    def prepare_tokens(self, x, masks=None):
        """(B, 3, H, W) -> (B, 1 + R + h*w, D): class token, registers, patches (positions added before registers).

        Raises:
            ShapeError: H or W is not a multiple of the patch size.
        """
        B, _, H, W = x.shape
        p = self.patch_size
        if H % p or W % p:
            raise ShapeError(
                f"vit input: expected H and W multiples of the patch size {p}, got {H}x{W}", actual=(H, W)
            )
        t = self.patch_embed(x)
        if masks is not None:
            t = torch.where(masks.unsqueeze(-1), self.mask_token.to(t.dtype).unsqueeze(0), t)
        t = torch.cat((self.cls_token.expand(B, -1, -1), t), dim=1)
        t = t + self.interpolate_pos_encoding(H // p, W // p)
        if self.register_tokens is not None:
            t = torch.cat((t[:, :1], self.register_tokens.expand(B, -1, -1), t[:, 1:]), dim=1)
        return t

    def get_intermediate_layers(
        self,
        x,
        n: int | Sequence[int] = 1,
        *,
        reshape: bool = False,
        return_class_token: bool = False,
        norm: bool = True,
    ):
        """Outputs of the chosen blocks, as DINOv2's ``get_intermediate_layers``.

        Args:
            x: (B, 3, H, W) normalised image, H and W multiples of the patch size.
            n: the last ``n`` blocks (int) or a list of 0-based block indices.
            reshape: patch tokens as (B, D, H/p, W/p) instead of (B, h*w, D).
            return_class_token: also return each block's class token (B, D).
            norm: apply the final LayerNorm to each output (Depth-Anything V2: True; the DINOv2 depth
                evaluation DPT: False).

        Returns:
            tuple of patch-token tensors, or of (patch tokens, class token) pairs.
        """
        B, _, H, W = x.shape
        take = range(len(self.blocks) - n, len(self.blocks)) if isinstance(n, int) else list(n)
        if any(not 0 <= i < len(self.blocks) for i in take):
            raise ConfigError(f"vit: block indices {list(take)} out of range 0..{len(self.blocks) - 1}")
        t = self.prepare_tokens(x)
        outs = []
        last = max(take)
        for i, blk in enumerate(self.blocks):
            t = blk(t)
            if i in take:
                outs.append(t)
            if i == last:
                break
        if norm:
            outs = [self.norm(o) for o in outs]
        cls = [o[:, 0] for o in outs]
        outs = [o[:, 1 + self.num_register_tokens :] for o in outs]
        if reshape:
            p = self.patch_size
            outs = [o.reshape(B, H // p, W // p, -1).permute(0, 3, 1, 2).contiguous() for o in outs]
        if return_class_token:
            return tuple(zip(outs, cls, strict=True))
        return tuple(outs)

    def forward(self, x):
        """Normalised class token (B, D) of the last block (the hub models' output)."""
        t = self.prepare_tokens(x)
        for blk in self.blocks:
            t = blk(t)
        return self.norm(t)[:, 0]


def build_dinov2_vit(
    encoder: str = "vits",
    *,
    patch_size: int = 14,
    num_register_tokens: int = 0,
    depth: int | None = None,
    init_values: float = 1.0,
) -> DinoVisionTransformer:
    """A DINOv2 ViT of a named size ("vits", "vitb", "vitl", "vitg"), random weights.

    Args:
        depth: fewer blocks than the architecture's (tests only); ``None`` = the full depth.

    Raises:
        ConfigError: unknown encoder name.
    """
    check_one_of("vit.encoder", encoder, VIT_ARCHS)
    a = VIT_ARCHS[encoder]
    return DinoVisionTransformer(
        embed_dim=a.embed_dim,
        depth=a.depth if depth is None else depth,
        num_heads=a.num_heads,
        patch_size=patch_size,
        num_register_tokens=num_register_tokens,
        ffn=a.ffn,
        init_values=init_values,
    )
