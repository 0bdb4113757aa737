"""The ``dinov2_dpt`` depth estimator: the BYOGG authors' monocular metric depth network.

A DINOv2 ViT (ViT-S in the paper) whose 14x14 patch embedding was resampled to 16x16, the
DINOv2 depth-evaluation DPT head, a 480x640 input normalised with ImageNet statistics in
0-255 units (mean 123.675, 116.28, 103.53; std 58.395, 57.12, 57.375), output
``relu(x) + min_depth`` clamped to ``[min_depth, max_depth] = [0, 2]`` m. It loads the authors'
checkpoint (``best_<model_name>.pt``, key ``"model.state_dict"``) strictly.

Frames of another size with the same aspect ratio are resized to ``input_hw`` (area when
shrinking, bilinear when enlarging) and the depth is resized back bilinearly (as the authors'
``encode_decode(rescale=True)``); another aspect ratio is an error, since the network would see
a stretched image: set ``input_hw`` (multiples of the patch size) to the camera's aspect instead.

Validity: a pixel is valid when ``min_depth_m < depth < max_depth_m`` (values clamped to the
maximum are saturated, not measurements). Needs ``pip install 'byogg[torch]'``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import cv2
import numpy as np
from numpy.typing import NDArray

from byogg.depth.base import DEPTH
from byogg.depth.checkpoints import DINOV2_DPT_LAYOUT, DINOV2_DPT_SOURCE, load_dinov2_dpt_weights
from byogg.depth.learned_common import (
    banded_depth_map,
    build_network,
    check_device_name,
    check_image_rgb_u8,
    resize_back,
)
from byogg.depth.vit_archs import ENCODERS
from byogg.errors import InputError, require_package
from byogg.types import DepthMap, RgbFrame
from byogg.validate import check_one_of, check_range, fail

__all__ = [
    "Dinov2DptConfig",
    "Dinov2DptDepth",
    "preprocess_dinov2_dpt",
    "AUTHORS_MEAN_255",
    "AUTHORS_STD_255",
]

AUTHORS_MEAN_255 = np.array([123.675, 116.28, 103.53], np.float32)
AUTHORS_STD_255 = np.array([58.395, 57.12, 57.375], np.float32)


@dataclass(frozen=True, slots=True)
class Dinov2DptConfig:
    """Parameters of the authors' depth network.

    Attributes:
        weights: path to the authors' checkpoint (``weights/depth/ckpts/best_<model_name>.pt`` from their
            weights.zip); required unless ``random_weights``.
        encoder: "vits" (the authors), "vitb", "vitl", "vitg".
        num_register_tokens: 0 (the authors) or 4 (DINOv2 with registers).
        patch_size: 16 (the authors' resampled patch embedding) or 14.
        input_hw: network input (height, width), multiples of ``patch_size``; the authors: (480, 640).
        min_depth_m, max_depth_m: output range (the authors: 0 and 2 m).
        final_norm: final LayerNorm on the tapped blocks (False in DINOv2's DPT depthers).
        device: "auto" (CUDA when available), "cpu", "cuda", "cuda:N".
        random_weights: random initialisation instead of a file (tests, benchmarks; not for use).
        seed: seed of the random initialisation.
        max_aspect_error: relative aspect-ratio difference between frame and ``input_hw`` tolerated by resizing.
    """

    weights: str = ""
    encoder: str = "vits"
    num_register_tokens: int = 0
    patch_size: int = 16
    input_hw: tuple[int, int] = (480, 640)
    min_depth_m: float = 0.0
    max_depth_m: float = 2.0
    final_norm: bool = False
    device: str = "auto"
    random_weights: bool = False
    seed: int = 0
    max_aspect_error: float = 0.02

    def __post_init__(self) -> None:
        c = "depth.dinov2_dpt"
        check_one_of(f"{c}.encoder", self.encoder, ENCODERS)
        check_one_of(f"{c}.num_register_tokens", self.num_register_tokens, (0, 4))
        check_one_of(f"{c}.patch_size", self.patch_size, (14, 16))
        try:
            hw = tuple(int(v) for v in self.input_hw)
        except (TypeError, ValueError):
            hw = ()
        if len(hw) != 2 or min(hw) <= 0 or hw[0] % self.patch_size or hw[1] % self.patch_size:
            fail(f"{c}.input_hw", f"(height, width), positive multiples of patch_size {self.patch_size}", self.input_hw)
        object.__setattr__(self, "input_hw", hw)
        if not 0 <= self.min_depth_m < self.max_depth_m:
            fail(f"{c}.min_depth_m, max_depth_m", "0 <= min < max", (self.min_depth_m, self.max_depth_m))
        check_device_name(self.device, component="dinov2_dpt")
        check_range(f"{c}.max_aspect_error", self.max_aspect_error, 0.0, 1.0, hi_open=True)


def preprocess_dinov2_dpt(image_rgb_u8: NDArray[np.uint8]) -> NDArray[np.float32]:
    """The authors' input transform: ``ToTensor`` (/255), x255, normalise with 0-255 ImageNet statistics.

    Args:
        image_rgb_u8: (H, W, 3) uint8 RGB at the network's input size.

    Returns:
        (1, 3, H, W) float32, computed in float32 in the same order as torchvision.
    """
    x = image_rgb_u8.astype(np.float32) / np.float32(255.0)
    x = np.float32(255.0) * x
    x = (x - AUTHORS_MEAN_255) / AUTHORS_STD_255
    return np.ascontiguousarray(x.transpose(2, 0, 1)[None])


def _fit_to_input(
    image: NDArray[np.uint8], input_hw: tuple[int, int], max_err: float, component: str
) -> NDArray[np.uint8]:
    h, w = image.shape[:2]
    H, W = input_hw
    if (h, w) == (H, W):
        return image
    err = abs((w / h) / (W / H) - 1.0)
    if err > max_err:
        raise InputError(
            f"depth.{component}: frame {w}x{h} (aspect {w / h:.3f}) does not match the network input {W}x{H} "
            f"(aspect {W / H:.3f}); set input_hw to multiples of the patch size with the frame's aspect"
        )
    interp = cv2.INTER_AREA if h > H else cv2.INTER_LINEAR
    return cv2.resize(image, (W, H), interpolation=interp)


class Dinov2DptDepth:
    """The authors' DINOv2-DPT depth network behind the :class:`~byogg.depth.base.DepthEstimator` protocol.

    Attributes:
        net: the :class:`~byogg.depth.nets.Dinov2DPTNet` (``backbone``, ``decode_head``), in eval mode.
        device: torch device it runs on.

    Raises:
        WeightsError: no weights given (and not ``random_weights``), missing file, wrong layout.
        MissingDependencyError: torch not installed.
    """

    def __init__(self, cfg: Dinov2DptConfig | None = None) -> None:
        self.cfg = cfg = cfg or Dinov2DptConfig()
        require_package("torch", "torch")
        from byogg.depth.nets import Dinov2DPTNet  # imports torch: only when the component is created

        def build() -> Any:
            return Dinov2DPTNet(
                cfg.encoder,
                num_register_tokens=cfg.num_register_tokens,
                patch_size=cfg.patch_size,
                min_depth=cfg.min_depth_m,
                max_depth=cfg.max_depth_m,
                final_norm=cfg.final_norm,
            )

        self.net, self.device = build_network(
            build,
            weights=cfg.weights,
            random_weights=cfg.random_weights,
            seed=cfg.seed,
            layout=DINOV2_DPT_LAYOUT,
            source=DINOV2_DPT_SOURCE,
            load=load_dinov2_dpt_weights,
            device=cfg.device,
            component="dinov2_dpt",
        )

    def predict_image(self, image_rgb_u8: NDArray[np.uint8]) -> NDArray[np.float32]:
        """(H, W, 3) uint8 RGB -> (H, W) float32 metres, clamped to [min_depth_m, max_depth_m].

        Raises:
            InputError: not an (H, W, 3) uint8 image, or an aspect ratio other than ``input_hw``'s.
        """
        torch = require_package("torch", "torch")
        img = check_image_rgb_u8(image_rgb_u8, component="dinov2_dpt")
        x = preprocess_dinov2_dpt(
            _fit_to_input(img, self.cfg.input_hw, self.cfg.max_aspect_error, "dinov2_dpt")
        )
        with torch.inference_mode():
            out = self.net(torch.from_numpy(x).to(self.device))
        return resize_back(out, img.shape[:2], align_corners=False)

    def predict(self, frame: RgbFrame) -> DepthMap:
        """Metric depth of ``frame`` (same size and intrinsics); valid where min < depth < max."""
        d = self.predict_image(frame.image_rgb_u8)
        return banded_depth_map(d, frame.intrinsics, self.cfg.min_depth_m, self.cfg.max_depth_m)


@DEPTH.register(
    "dinov2_dpt",
    config=Dinov2DptConfig,
    extra="torch",
    requires=("torch",),
    summary="the authors' DINOv2 ViT + DPT metric depth (their checkpoint; 480x640, 0-2 m)",
)
def _make_dinov2_dpt(cfg: Dinov2DptConfig) -> Dinov2DptDepth:
    return Dinov2DptDepth(cfg)
