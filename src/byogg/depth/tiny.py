"""The ``tiny`` depth estimator: the embedded monocular metric depth network, run with onnxruntime.

Core install only (numpy, OpenCV, onnxruntime; no torch). The weights ship in the package
(``byogg/depth/weights/tiny_depth.onnx``) with the recipe they came from next to them
(``tiny_depth.json``: config, seeds, data commands, measured metrics; see docs/depth.md).

ONNX contract (what :func:`check_onnx_io` accepts):

* input ``image``: (N, 3, H, W) float32 RGB in [0, 1];
* input ``intrinsics``: (N, 4) float32 ``fx fy cx cy`` in pixels of that input;
* output ``depth``: (N, 1, H, W) float32 metres along z (OpenCV camera frame).

The frame is resized to ``input_size_wh`` (the intrinsics are scaled with it), the network predicts
metric depth at that size (it is intrinsics-aware: the focal length rescales its output, so other
cameras stay metric), and the prediction is resized back to the frame's size bilinearly. Optionally
(``guide_radius_px``) the resized depth is then refined with the guided filter
(:func:`byogg.depth.guided.guided_filter`), the frame's grey image as the guide, so object edges follow the
image's edges instead of ramping over the upsampling's pixels. Pixels outside
``[min_depth_m, max_depth_m]`` are invalid (0 in ``depth_m``).

Out-of-distribution caution: with ``flip_average`` the network sees the frame and its mirror; the median over
the pixels (every other one in each direction) of ``|log d - log mirror(d_mirrored)|`` (:attr:`TinyDepth.last_flip_disagreement`) is small on frames
like its training renders and large on frames it does not understand. Above ``caution_flip_disagreement``
the component logs a one-line warning (once per instance). How well it separates the network's own renders
from real frames is measured in docs/depth.md.
"""

from __future__ import annotations

import logging
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import cv2
import numpy as np
import onnxruntime as ort
from numpy.typing import NDArray

from byogg.depth.base import DEPTH
from byogg.depth.guided import grey_guide, guided_filter
from byogg.depth.learned_common import check_image_rgb_u8
from byogg.errors import InputError, WeightsError
from byogg.geometry.camera import Intrinsics
from byogg.types import DepthMap, RgbFrame
from byogg.validate import check_int, check_positive, fail

__all__ = [
    "TinyDepthConfig",
    "TinyDepth",
    "CAUTION_FLIP_DISAGREEMENT",
    "DEFAULT_WEIGHTS",
    "resize_rgb",
    "network_input",
    "check_onnx_io",
    "ONNX_INPUTS",
    "ONNX_OUTPUT",
]

log = logging.getLogger(__name__)

DEFAULT_WEIGHTS = Path(__file__).resolve().parent / "weights" / "tiny_depth.onnx"
ONNX_INPUTS = {"image": 4, "intrinsics": 2}
ONNX_OUTPUT = ("depth", 4)
F32 = NDArray[np.float32]
#: The default caution threshold of :class:`TinyDepthConfig`: the 0.95 quantile of the shipped weights' flip
#: disagreement on their own-world validation frames (0.130; scripts/depth_ood_score.py, docs/depth.md).
#: Other weights need their own (``caution_flip_disagreement``).
CAUTION_FLIP_DISAGREEMENT = 0.13


@dataclass(frozen=True, slots=True)
class TinyDepthConfig:
    """The embedded depth network.

    Attributes:
        weights: ONNX file (None: the shipped ``byogg/depth/weights/tiny_depth.onnx``).
        input_size_wh: network input size (width, height) the frame is resized to (None: the size stored in
            the ONNX file's metadata ``input_size_wh``, the training size; 320x240 if it has none).
        threads: onnxruntime intra-op threads (0: onnxruntime's choice).
        min_depth_m: predictions at or below are invalid.
        max_depth_m: predictions above are invalid (the training data reaches 3 m).
        warmup: run the network once when created, so the first frame (the trigger frame) is not slow.
        flip_average: also predict the horizontally mirrored frame (principal point mirrored, as the training
            flips) and average the two, in one batch of 2 (test-time augmentation); its gain in delta1 and its
            cost per frame are measured in docs/results/depth.md.
        guide_radius_px: refine the prediction resized to the frame with the guided filter, the frame's grey
            image as the guide, in windows of ``2 r + 1`` pixels (0: no refinement, plain bilinear resizing).
        guide_eps: the guided filter's regularisation (grey levels in [0, 1], squared): image contrasts well
            below ``sqrt(guide_eps)`` are smoothed over, stronger edges are followed.
        caution_flip_disagreement: log a warning (once) when a frame's flip disagreement (the module
            docstring) exceeds this, natural-log units (0: never; needs ``flip_average``).
    """

    weights: str | None = None
    input_size_wh: tuple[int, int] | None = None
    threads: int = 2
    min_depth_m: float = 0.05
    max_depth_m: float = 3.0
    warmup: bool = True
    flip_average: bool = True
    guide_radius_px: int = 0
    guide_eps: float = 1e-3
    caution_flip_disagreement: float = CAUTION_FLIP_DISAGREEMENT

    def __post_init__(self) -> None:
        if self.input_size_wh is not None:
            wh = tuple(int(v) for v in self.input_size_wh)
            if len(wh) != 2 or min(wh) < 32:
                fail("depth.tiny.input_size_wh", "(width, height) >= 32 px", self.input_size_wh)
            object.__setattr__(self, "input_size_wh", wh)
        check_int("depth.tiny.threads", self.threads, min_value=0)
        if int(self.guide_radius_px) != self.guide_radius_px or self.guide_radius_px < 0:
            fail("depth.tiny.guide_radius_px", "an integer >= 0", self.guide_radius_px)
        check_positive("depth.tiny.guide_eps", self.guide_eps)
        check_positive("depth.tiny.caution_flip_disagreement", self.caution_flip_disagreement, allow_zero=True)
        if not 0 <= self.min_depth_m < self.max_depth_m:  # max_depth_m may be inf (no upper bound)
            fail("depth.tiny.min_depth_m, max_depth_m", "0 <= min < max", (self.min_depth_m, self.max_depth_m))

    @property
    def weights_path(self) -> Path:
        return Path(self.weights) if self.weights else DEFAULT_WEIGHTS


def resize_rgb(image_rgb_u8: NDArray[np.uint8], size_wh: tuple[int, int]) -> NDArray[np.uint8]:
    """Resize an (H, W, 3) uint8 image to ``size_wh`` (area averaging when shrinking, bilinear otherwise).

    Training (:mod:`byogg.training.data`) uses this same function, so train and test inputs match.
    """
    h, w = image_rgb_u8.shape[:2]
    if (w, h) == tuple(size_wh):
        return image_rgb_u8
    interp = cv2.INTER_AREA if size_wh[0] < w and size_wh[1] < h else cv2.INTER_LINEAR
    return cv2.resize(image_rgb_u8, tuple(size_wh), interpolation=interp)


def network_input(image_rgb_u8: NDArray[np.uint8], intrinsics: Intrinsics) -> tuple[F32, F32]:
    """The ONNX inputs for one image already at the network size.

    Args:
        image_rgb_u8: (h, w, 3) uint8 RGB.
        intrinsics: the camera of that image (size h x w).

    Returns:
        ``image`` (1, 3, h, w) float32 in [0, 1] and ``intrinsics`` (1, 4) float32 ``fx fy cx cy``.
    """
    x = np.ascontiguousarray(image_rgb_u8.transpose(2, 0, 1)[None], dtype=np.float32) * np.float32(1 / 255)
    k = np.array([[intrinsics.fx, intrinsics.fy, intrinsics.cx, intrinsics.cy]], dtype=np.float32)
    return x, k


def check_onnx_io(session: Any, path: Path | str) -> None:
    """Raise :class:`WeightsError` unless ``session`` has the ``tiny`` ONNX contract (names and ranks)."""
    try:
        ins = {i.name: len(i.shape) for i in session.get_inputs()}
        outs = [(o.name, len(o.shape)) for o in session.get_outputs()]
    except UnicodeDecodeError:  # onnxruntime decodes the names as UTF-8
        raise WeightsError(f"{path}: the model's input or output names are not UTF-8 text (a damaged file?)") from None
    if ins != ONNX_INPUTS or len(outs) != 1 or outs[0] != ONNX_OUTPUT:
        raise WeightsError(
            f"{path}: not a 'tiny' depth model: expected inputs image (N,3,H,W) + intrinsics (N,4) and output "
            f"depth (N,1,H,W), got inputs {ins} and outputs {dict(outs)}"
        )


def _stored_size(session: Any, path: Path) -> tuple[int, int]:
    try:
        meta = session.get_modelmeta().custom_metadata_map
    except UnicodeDecodeError:  # onnxruntime decodes the metadata as UTF-8
        raise WeightsError(f"{path}: the model's metadata is not UTF-8 text (a damaged file?)") from None
    if "input_size_wh" not in meta:
        return (320, 240)
    try:
        w, h = (int(v) for v in meta["input_size_wh"].split())
    except ValueError:
        raise WeightsError(
            f"{path}: bad input_size_wh metadata {meta['input_size_wh']!r} (expected 'W H')"
        ) from None
    if min(w, h) < 32 or max(w, h) > 4096:
        raise WeightsError(f"{path}: input_size_wh metadata {w}x{h}; expected 32x32 to 4096x4096")
    return (w, h)


class TinyDepth:
    """Monocular metric depth with the embedded ONNX network (CPU, onnxruntime)."""

    def __init__(self, cfg: TinyDepthConfig | None = None) -> None:
        self.cfg = cfg or TinyDepthConfig()
        path = self.cfg.weights_path
        if not path.is_file():
            hint = (
                " (the shipped weights are missing from the install; retrain with docs/depth.md)"
                if path == DEFAULT_WEIGHTS
                else ""
            )
            raise WeightsError(f"{path}: 'tiny' depth weights file not found{hint}; expected an ONNX file")
        so = ort.SessionOptions()
        so.intra_op_num_threads = self.cfg.threads
        so.inter_op_num_threads = 1
        so.graph_optimization_level = ort.GraphOptimizationLevel.ORT_ENABLE_ALL
        try:
            self.session = ort.InferenceSession(os.fspath(path), so, providers=["CPUExecutionProvider"])
        except Exception as exc:  # onnxruntime raises its own exception types
            msg = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
            raise WeightsError(f"{path}: not a readable ONNX model ({msg})") from None
        check_onnx_io(self.session, path)
        self.path = path
        self.input_size_wh: tuple[int, int] = self.cfg.input_size_wh or _stored_size(self.session, path)
        self.last_flip_disagreement: float | None = None
        self._cautioned = False
        if self.cfg.warmup:
            w, h = self.input_size_wh
            x = np.zeros((1, 3, h, w), np.float32)
            k = np.array([[w, w, (w - 1) / 2, (h - 1) / 2]], np.float32)
            self.session.run(None, {"image": x, "intrinsics": k})

    def predict_array(self, image_rgb_u8: np.ndarray, intrinsics: Intrinsics) -> F32:
        """Unmasked metric depth (H, W) float32 metres for one (H, W, 3) uint8 RGB image of ``intrinsics``' size.

        Raises:
            InputError: wrong dtype, channel count, size, or a size that disagrees with the intrinsics.
        """
        img = check_image_rgb_u8(image_rgb_u8, component="tiny")
        h, w = img.shape[:2]
        if (w, h) != intrinsics.size_wh:
            raise InputError(
                f"depth.tiny: image is {w}x{h} but the intrinsics are for {intrinsics.width_px}x{intrinsics.height_px}"
            )
        if min(w, h) < 32:
            raise InputError(f"depth.tiny: image too small ({w}x{h}); expected at least 32x32")
        size = self.input_size_wh
        x, k = network_input(resize_rgb(img, size), intrinsics.scaled(*size))
        if self.cfg.flip_average:
            x = np.concatenate([x, x[..., ::-1]])
            k = np.concatenate([k, k])
            k[1, 2] = (size[0] - 1) - k[1, 2]
        (y,) = self.session.run(None, {"image": np.ascontiguousarray(x), "intrinsics": k})
        y = np.asarray(y, dtype=np.float32)
        if self.cfg.flip_average:
            a, b = y[0, 0], y[1, 0, :, ::-1]
            d = 0.5 * (a + b)
            if self.cfg.caution_flip_disagreement > 0:  # on every other pixel each way: 0.1-0.2 ms
                r = np.maximum(a[::2, ::2], 1e-3) / np.maximum(b[::2, ::2], 1e-3)
                self.last_flip_disagreement = float(np.median(np.abs(np.log(r))))
        else:
            d = y.reshape(size[1], size[0])
        if (w, h) != size:
            d = cv2.resize(d, (w, h), interpolation=cv2.INTER_LINEAR)
        if self.cfg.guide_radius_px:
            d = guided_filter(grey_guide(img), d, int(self.cfg.guide_radius_px), self.cfg.guide_eps)
        return d

    def predict(self, frame: RgbFrame) -> DepthMap:
        """Metric depth of ``frame`` (its size and intrinsics), invalid outside the configured band."""
        d = self.predict_array(frame.image_rgb_u8, frame.intrinsics)
        thr = self.cfg.caution_flip_disagreement
        score = self.last_flip_disagreement
        if thr > 0 and self.cfg.flip_average and not self._cautioned and score is not None and score > thr:
            self._cautioned = True
            log.warning(
                "frame %d looks unlike the synthetic training images (flip disagreement %.2f > %.2f): "
                "its metric depth is likely wrong; on real images use a depth camera (--depth sensor)",
                frame.index, score, thr,
            )
        return DepthMap.from_raw(d, frame.intrinsics, min_m=self.cfg.min_depth_m, max_m=self.cfg.max_depth_m)


@DEPTH.register(
    "tiny",
    config=TinyDepthConfig,
    summary="embedded monocular depth CNN (ONNX, CPU) trained on synthetic tabletops only: metric on such "
    "renders, wrong on real camera images (there use sensor or a published network)",
)
def _make_tiny(cfg: TinyDepthConfig) -> TinyDepth:
    return TinyDepth(cfg)
