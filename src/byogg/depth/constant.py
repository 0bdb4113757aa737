"""The ``constant`` depth estimator: one depth everywhere, the baseline a monocular network has to beat.

A network that has learnt nothing about an image but the depths of its training set does best, in AbsRel,
by predicting their median; ``byogg eval depth --model constant`` gives that floor on any data set. The
default, 0.646 m, is the median depth over the pixels of the shipped ``tiny`` weights' training images (the
handcam views of ``scripts/tiny_depth_recipe.sh``; docs/results/depth.md gives the command that measured it).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from byogg.depth.base import DEPTH
from byogg.types import DepthMap, RgbFrame
from byogg.validate import check_positive

__all__ = ["ConstantDepthConfig", "ConstantDepth", "TRAINING_MEDIAN_DEPTH_M"]

#: The median depth of the shipped ``tiny`` weights' training pixels, metres (module docstring).
TRAINING_MEDIAN_DEPTH_M = 0.646


@dataclass(frozen=True, slots=True)
class ConstantDepthConfig:
    """One depth for every pixel.

    Attributes:
        depth_m: the depth of every pixel, metres (default: :data:`TRAINING_MEDIAN_DEPTH_M`).
    """

    depth_m: float = TRAINING_MEDIAN_DEPTH_M

    def __post_init__(self) -> None:
        check_positive("depth.constant.depth_m", self.depth_m)


class ConstantDepth:
    """Predicts ``depth_m`` at every pixel of any frame (all valid)."""

    def __init__(self, cfg: ConstantDepthConfig | None = None) -> None:
        self.cfg = cfg or ConstantDepthConfig()

    def predict(self, frame: RgbFrame) -> DepthMap:
        """A (H, W) map of ``depth_m`` metres in the frame's camera."""
        h, w = frame.image_rgb_u8.shape[:2]
        return DepthMap.from_raw(np.full((h, w), self.cfg.depth_m, np.float32), frame.intrinsics, min_m=0.0)


@DEPTH.register(
    "constant", config=ConstantDepthConfig, summary="one depth everywhere (the training median): a baseline, not a model"
)
def _make_constant(cfg: ConstantDepthConfig) -> ConstantDepth:
    return ConstantDepth(cfg)
