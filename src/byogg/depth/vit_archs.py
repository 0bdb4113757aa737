"""DINOv2 encoder sizes (plain data, no torch): the S/B/L/g table shared by the learned depth models.

Values are those of the official DINOv2 hub models (``dinov2_vit{s,b,l,g}14``) and of the
Depth-Anything V2 encoders. ``out_indices`` are the blocks whose outputs feed the DPT heads
(DINOv2 depth evaluation and Depth-Anything V2 use the same ones).
"""

from __future__ import annotations

from dataclasses import dataclass

__all__ = ["VitArch", "VIT_ARCHS", "ENCODERS", "PRETRAIN_GRID"]


@dataclass(frozen=True, slots=True)
class VitArch:
    """One DINOv2 encoder size.

    Attributes:
        embed_dim: token width D.
        depth: number of transformer blocks.
        num_heads: attention heads (head width is D / num_heads = 64).
        ffn: "mlp" (fc1-GELU-fc2) or "swiglu" (w12-SiLU-gate-w3, ViT-g only).
        out_indices: blocks (0-based) tapped by the DPT heads.
    """

    embed_dim: int
    depth: int
    num_heads: int
    ffn: str
    out_indices: tuple[int, int, int, int]


VIT_ARCHS: dict[str, VitArch] = {
    "vits": VitArch(384, 12, 6, "mlp", (2, 5, 8, 11)),
    "vitb": VitArch(768, 12, 12, "mlp", (2, 5, 8, 11)),
    "vitl": VitArch(1024, 24, 16, "mlp", (4, 11, 17, 23)),
    "vitg": VitArch(1536, 40, 24, "swiglu", (9, 19, 29, 39)),
}
ENCODERS: tuple[str, ...] = tuple(VIT_ARCHS)

PRETRAIN_GRID = 37
"""Side of the position-embedding grid of every DINOv2 checkpoint (518 / 14 = 37, 1 + 37*37 = 1370 rows)."""
