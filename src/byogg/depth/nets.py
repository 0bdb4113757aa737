"""The two learned depth networks as ``torch.nn.Module`` (encoder + decoder, checkpoint key names).

* :class:`Dinov2DPTNet`: the BYOGG authors' depther (``build_dinov2_depther``): DINOv2 backbone
  (``backbone.*``; patch embedding resampled to 16 px, 480x640 input, 30x40 tokens) and the DINOv2
  depth-evaluation DPT head (``decode_head.*``); blocks 2, 5, 8, 11 (ViT-S) with class tokens and,
  as the hub DPT depthers, without the final norm.
* :class:`DepthAnythingV2Net`: Depth-Anything V2 (``pretrained.*``, ``depth_head.*``); normed outputs
  of the same blocks, patch 14.

Both expose ``backbone`` and ``decode_head`` (the encoder and the decoder) for freezing or fine-tuning.
Inputs are normalised images (B, 3, H, W) with H, W multiples of the patch size; outputs (B, 1, H, W).
Importing this module needs torch.
"""

from __future__ import annotations

from collections.abc import Sequence

from byogg.depth.dpt_heads import DepthAnythingDPTHead, Dinov2DPTHead
from byogg.depth.vit import build_dinov2_vit
from byogg.depth.vit_archs import VIT_ARCHS
from byogg.errors import require_package

torch = require_package("torch", "torch")
from torch import nn  # noqa: E402

__all__ = ["Dinov2DPTNet", "DepthAnythingV2Net", "DEPTH_ANYTHING_V2_HEADS"]

DEPTH_ANYTHING_V2_HEADS: dict[str, tuple[int, tuple[int, int, int, int]]] = {
    "vits": (64, (48, 96, 192, 384)),
    "vitb": (128, (96, 192, 384, 768)),
    "vitl": (256, (256, 512, 1024, 1024)),
    "vitg": (384, (1536, 1536, 1536, 1536)),
}
"""Depth-Anything V2 decoder sizes per encoder: (features, out_channels), as in its ``run.py``."""


class Dinov2DPTNet(nn.Module):
    """BYOGG authors' monocular depth network.

    Args:
        encoder: "vits" (the authors), "vitb", "vitl", "vitg".
        num_register_tokens: 0 (the authors) or 4.
        patch_size: 16 (the authors' resampled patch embedding) or 14.
        min_depth, max_depth: output range in metres (the authors: 0, 2).
        final_norm: apply the final LayerNorm to the tapped blocks (hub DPT depthers: False).
        out_indices: tapped blocks; ``None`` = the DINOv2 defaults for the size.
        depth: fewer transformer blocks (tests only).
    """

    def __init__(
        self,
        encoder: str = "vits",
        *,
        num_register_tokens: int = 0,
        patch_size: int = 16,
        min_depth: float = 0.0,
        max_depth: float = 2.0,
        final_norm: bool = False,
        out_indices: Sequence[int] | None = None,
        depth: int | None = None,
    ) -> None:
        super().__init__()
        self.out_indices = tuple(out_indices or VIT_ARCHS[encoder].out_indices)
        self.final_norm = final_norm
        self.min_depth, self.max_depth = float(min_depth), float(max_depth)
        self.backbone = build_dinov2_vit(
            encoder, patch_size=patch_size, num_register_tokens=num_register_tokens, depth=depth
        )
        self.decode_head = Dinov2DPTHead(
            self.backbone.embed_dim,
            channels=256,
            readout_type="project",
            min_depth=min_depth,
            max_depth=max_depth,
        )

    def forward(self, x, *, clamp: bool = True):
        """(B, 3, H, W) normalised -> (B, 1, H, W) metres for H, W multiples of 16 (of the patch).

        Args:
            clamp: clamp to [min_depth, max_depth] as the authors' ``encode_decode`` does at
                inference; their training losses see the unclamped head output (``clamp=False``).
        """
        feats = self.backbone.get_intermediate_layers(
            x, self.out_indices, reshape=True, return_class_token=True, norm=self.final_norm
        )
        out = self.decode_head(feats)
        return out.clamp(self.min_depth, self.max_depth) if clamp else out


class DepthAnythingV2Net(nn.Module):
    """Depth-Anything V2 (official layout: ``pretrained`` = DINOv2 encoder, ``depth_head`` = DPT).

    Args:
        encoder: "vits", "vitb", "vitl" (released) or "vitg".
        variant: "relative" (output: affine-invariant disparity) or "metric" (metres, sigmoid x max_depth).
        max_depth: metric scale (20 indoor / Hypersim, 80 outdoor / Virtual KITTI).
        depth: fewer transformer blocks (tests only); then ``out_indices`` must be given.
    """

    def __init__(
        self,
        encoder: str = "vits",
        *,
        variant: str = "relative",
        max_depth: float = 20.0,
        out_indices: Sequence[int] | None = None,
        depth: int | None = None,
    ) -> None:
        super().__init__()
        self.out_indices = tuple(out_indices or VIT_ARCHS[encoder].out_indices)
        self.variant = variant
        self.pretrained = build_dinov2_vit(encoder, patch_size=14, depth=depth)
        features, out_channels = DEPTH_ANYTHING_V2_HEADS[encoder]
        self.depth_head = DepthAnythingDPTHead(
            self.pretrained.embed_dim, features, out_channels, output=variant, max_depth=max_depth
        )

    @property
    def backbone(self):
        """The DINOv2 encoder (``pretrained`` in the checkpoint)."""
        return self.pretrained

    @property
    def decode_head(self):
        """The DPT decoder (``depth_head`` in the checkpoint)."""
        return self.depth_head

    def forward(self, x):
        """(B, 3, H, W) ImageNet-normalised, H and W multiples of 14 -> (B, 1, H, W) disparity or metres."""
        ph, pw = x.shape[-2] // 14, x.shape[-1] // 14
        feats = self.pretrained.get_intermediate_layers(
            x, self.out_indices, return_class_token=True, norm=True
        )
        return self.depth_head(feats, ph, pw)
