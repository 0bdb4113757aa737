"""The ``depth_anything_v2`` depth estimator: official Depth-Anything V2 checkpoints (S/B/L), relative or metric.

Network and preprocessing follow the official ``DepthAnythingV2.infer_image``: RGB / 255 (float64),
resize with the shorter side to at least ``input_size`` (518) keeping the aspect ratio, both sides
rounded to a multiple of 14 (``np.round``), bicubic (``cv2.INTER_CUBIC``), ImageNet mean/std, and
the prediction resized back to the frame bilinearly with ``align_corners=True``. 640x480 runs at
686x518 (49x37 patches).

Variants:

* ``metric`` (default; ``depth_anything_v2_metric_{hypersim,vkitti}_vit*.pth``): sigmoid x
  ``max_depth_m`` (20 for Hypersim / indoor, 80 for Virtual KITTI / outdoor), metres.
* ``relative`` (``depth_anything_v2_vit*.pth``): the network predicts affine-invariant
  **disparity**, not metres. :meth:`DepthAnythingV2Depth.predict` then needs the affine alignment
  the user knows for the camera, ``depth_m = 1 / (disparity_scale * disparity + disparity_shift)``;
  without ``disparity_scale`` it raises :class:`~byogg.errors.ConfigError` (a relative map is never
  passed off as metric). :meth:`~DepthAnythingV2Depth.predict_raw` returns the disparity itself.

Validity: ``min_depth_m < depth < max_depth_m``. Needs ``pip install 'byogg[torch]'``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import cv2
import numpy as np
from numpy.typing import NDArray

from byogg.depth.base import DEPTH
from byogg.depth.checkpoints import (
    DEPTH_ANYTHING_V2_LAYOUT,
    DEPTH_ANYTHING_V2_SOURCE,
    load_depth_anything_v2_weights,
)
from byogg.depth.learned_common import (
    banded_depth_map,
    build_network,
    check_device_name,
    check_image_rgb_u8,
    resize_back,
)
from byogg.depth.vit_archs import ENCODERS
from byogg.errors import ConfigError, require_package
from byogg.types import DepthMap, RgbFrame
from byogg.validate import check_one_of, check_positive, fail

__all__ = [
    "DepthAnythingV2Config",
    "DepthAnythingV2Depth",
    "depth_anything_v2_input_size",
    "preprocess_depth_anything_v2",
    "IMAGENET_MEAN",
    "IMAGENET_STD",
]

IMAGENET_MEAN = np.array([0.485, 0.456, 0.406])
IMAGENET_STD = np.array([0.229, 0.224, 0.225])


@dataclass(frozen=True, slots=True)
class DepthAnythingV2Config:
    """Parameters of a Depth-Anything V2 model.

    Attributes:
        weights: path to an official checkpoint (``.pth``; the ``-hf`` ``.safetensors`` also loads);
            required unless ``random_weights``.
        encoder: "vits", "vitb", "vitl" (released sizes) or "vitg".
        variant: "metric" (metres) or "relative" (disparity; see the module docstring).
        max_depth_m: metric scale of the checkpoint (20 Hypersim, 80 Virtual KITTI); also the upper
            validity bound.
        min_depth_m: lower validity bound.
        input_size: lower bound of the shorter side before rounding to multiples of 14 (518).
        disparity_scale, disparity_shift: relative variant only, ``depth_m = 1 / (scale * disparity + shift)``.
        device: "auto" (CUDA when available), "cpu", "cuda", "cuda:N".
        random_weights: random initialisation instead of a file (tests, benchmarks; not for use).
        seed: seed of the random initialisation.
    """

    weights: str = ""
    encoder: str = "vits"
    variant: str = "metric"
    max_depth_m: float = 20.0
    min_depth_m: float = 0.01
    input_size: int = 518
    disparity_scale: float | None = None
    disparity_shift: float = 0.0
    device: str = "auto"
    random_weights: bool = False
    seed: int = 0

    def __post_init__(self) -> None:
        c = "depth.depth_anything_v2"
        check_one_of(f"{c}.encoder", self.encoder, ENCODERS)
        check_one_of(f"{c}.variant", self.variant, ("metric", "relative"))
        if not 0 <= self.min_depth_m < self.max_depth_m:
            fail(f"{c}.min_depth_m, max_depth_m", "0 <= min < max", (self.min_depth_m, self.max_depth_m))
        if int(self.input_size) != self.input_size or self.input_size < 14:
            fail(f"{c}.input_size", "an integer >= 14", self.input_size)
        if self.disparity_scale is not None:
            check_positive(f"{c}.disparity_scale", self.disparity_scale)
            if self.variant == "metric":
                fail(f"{c}.disparity_scale", "None for variant 'metric' (it applies to 'relative' only)",
                     self.disparity_scale)
        check_device_name(self.device, component="depth_anything_v2")


def _multiple_of_14(x: float, min_val: int) -> int:
    """Depth-Anything's ``constrain_to_multiple_of`` (np.round, then ceil if below ``min_val``)."""
    y = int(np.round(x / 14) * 14)
    if y < min_val:
        y = int(np.ceil(x / 14) * 14)
    return y


def depth_anything_v2_input_size(h: int, w: int, input_size: int = 518) -> tuple[int, int]:
    """Network input (height, width) for an h x w image: 'lower_bound' resize, multiples of 14.

    Example:
        >>> depth_anything_v2_input_size(480, 640)
        (518, 686)
    """
    scale = max(input_size / h, input_size / w)
    return _multiple_of_14(scale * h, input_size), _multiple_of_14(scale * w, input_size)


def preprocess_depth_anything_v2(
    image_rgb_u8: NDArray[np.uint8], input_size: int = 518
) -> NDArray[np.float32]:
    """The official transform: /255 (float64), INTER_CUBIC resize, ImageNet normalisation, CHW.

    Returns:
        (1, 3, h, w) float32 with h, w from :func:`depth_anything_v2_input_size`.
    """
    h, w = image_rgb_u8.shape[:2]
    nh, nw = depth_anything_v2_input_size(h, w, input_size)
    x = image_rgb_u8 / 255.0
    x = cv2.resize(x, (nw, nh), interpolation=cv2.INTER_CUBIC)
    x = (x - IMAGENET_MEAN) / IMAGENET_STD
    return np.ascontiguousarray(x.transpose(2, 0, 1)).astype(np.float32)[None]


class DepthAnythingV2Depth:
    """Depth-Anything V2 behind the :class:`~byogg.depth.base.DepthEstimator` protocol.

    Attributes:
        net: the :class:`~byogg.depth.nets.DepthAnythingV2Net` (``backbone``, ``decode_head``), in eval mode.
        device: torch device it runs on.

    Raises:
        WeightsError: no weights given (and not ``random_weights``), missing file, wrong layout.
        MissingDependencyError: torch not installed.
    """

    def __init__(self, cfg: DepthAnythingV2Config | None = None) -> None:
        self.cfg = cfg = cfg or DepthAnythingV2Config()
        require_package("torch", "torch")
        from byogg.depth.nets import DepthAnythingV2Net  # imports torch: only when the component is created

        def build() -> Any:
            return DepthAnythingV2Net(cfg.encoder, variant=cfg.variant, max_depth=cfg.max_depth_m)

        self.net, self.device = build_network(
            build,
            weights=cfg.weights,
            random_weights=cfg.random_weights,
            seed=cfg.seed,
            layout=DEPTH_ANYTHING_V2_LAYOUT,
            source=DEPTH_ANYTHING_V2_SOURCE,
            load=load_depth_anything_v2_weights,
            device=cfg.device,
            component="depth_anything_v2",
        )

    def predict_raw(self, image_rgb_u8: NDArray[np.uint8]) -> NDArray[np.float32]:
        """(H, W, 3) uint8 RGB -> (H, W) float32 network output: metres (metric) or disparity (relative).

        Raises:
            InputError: not an (H, W, 3) uint8 image.
        """
        torch = require_package("torch", "torch")
        img = check_image_rgb_u8(image_rgb_u8, component="depth_anything_v2")
        x = preprocess_depth_anything_v2(img, self.cfg.input_size)
        with torch.inference_mode():
            out = self.net(torch.from_numpy(x).to(self.device))
        return resize_back(out, img.shape[:2], align_corners=True)

    def predict(self, frame: RgbFrame) -> DepthMap:
        """Metric depth of ``frame`` (same size and intrinsics).

        Raises:
            ConfigError: relative variant without ``disparity_scale`` (its output is not metric).
        """
        cfg = self.cfg
        if cfg.variant == "relative" and cfg.disparity_scale is None:
            raise ConfigError(
                "depth.depth_anything_v2: variant 'relative' predicts affine-invariant disparity, not metres; use a "
                "metric checkpoint (variant='metric') or set disparity_scale/disparity_shift "
                "(depth_m = 1 / (scale * disparity + shift))"
            )
        out = self.predict_raw(frame.image_rgb_u8)
        if cfg.variant == "relative":
            den = np.float32(cfg.disparity_scale) * out + np.float32(cfg.disparity_shift)
            with np.errstate(divide="ignore", invalid="ignore"):
                out = np.where(den > 0, 1.0 / den, 0.0).astype(np.float32)
        return banded_depth_map(out, frame.intrinsics, cfg.min_depth_m, cfg.max_depth_m)


@DEPTH.register(
    "depth_anything_v2",
    config=DepthAnythingV2Config,
    extra="torch",
    requires=("torch",),
    summary="Depth-Anything V2 (official checkpoints, S/B/L; metric, or relative with a disparity alignment)",
)
def _make_depth_anything_v2(cfg: DepthAnythingV2Config) -> DepthAnythingV2Depth:
    return DepthAnythingV2Depth(cfg)
