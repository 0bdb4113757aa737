"""``DPVOOdometry``: DPVO behind byogg's :class:`~byogg.odometry.base.Odometry` protocol, made metric at F0.

World = camera of F0 (DPVO's first frame, whose pose it keeps fixed). Each ``update`` runs one
DPVO step and reports the newest frame's pose ``T_world_cam = inverse(T_cam_world)`` with its
translation multiplied by the metric scale ``alpha*``: the median ratio between D0 (4x4 pooled to
DPVO's 1/4 resolution) and the inverse depths DPVO gives F0's patches, over the patches whose
pooled depth lies in the band (:func:`byogg.odometry.scale.metric_scale_from_patches`).

``tracking_ok`` is False (the last good pose is repeated) until DPVO has initialised (``init_frames``
kept frames; before that its poses are not estimates) and a finite scale exists, and on a step whose
bundle adjustment failed or whose pose is not finite. Images are cropped at the bottom/right to
multiples of 16 (as the reference's loaders do; the intrinsics are unchanged) and fed as BGR.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import torch

from byogg.errors import ShapeError
from byogg.odometry.dpvo.config import DPVOConfig
from byogg.odometry.dpvo.lie import se3_inv, se3_matrix
from byogg.odometry.dpvo.runtime import DPVOTracker
from byogg.odometry.dpvo.weights import load_network, random_network
from byogg.odometry.scale import metric_scale_from_patches
from byogg.types import DepthMap, OdometryResult, RgbFrame

__all__ = ["DPVOOdometry", "DPVOStats", "resolve_device"]


def resolve_device(name: str) -> torch.device:
    """"auto" -> CUDA when available, else CPU; otherwise ``torch.device(name)``."""
    if name == "auto":
        return torch.device("cuda" if torch.cuda.is_available() else "cpu")
    return torch.device(name)


@dataclass
class DPVOStats:
    """Counters of the current approach: frames given, frames DPVO kept, keyframes held, edges, the scale."""

    frames: int = 0
    kept: int = 0
    keyframes: int = 0
    edges: int = 0
    scale_m_per_unit: float = math.nan
    initialized: bool = False


class DPVOOdometry:
    """DPVO odometry (see the module docstring). Create it through ``ODOMETRY.create("dpvo", cfg)``."""

    def __init__(self, cfg: DPVOConfig, net=None) -> None:
        """``net``: an already loaded :class:`~byogg.odometry.dpvo.net.DPVONet` (else ``cfg.weights`` is read)."""
        self.cfg = cfg
        self.device = resolve_device(cfg.device)
        if cfg.threads > 0 and self.device.type == "cpu":
            torch.set_num_threads(cfg.threads)
        if net is None:
            net = random_network(cfg.seed) if cfg.random_weights else load_network(cfg.weights, "cpu")
        self.net = net.to(self.device).eval()
        self.tracker: DPVOTracker | None = None
        self.stats = DPVOStats()
        self._depth0: np.ndarray | None = None
        self._last = np.eye(4)
        self._size: tuple[int, int] = (0, 0)

    def reset(self) -> None:
        self.tracker = None
        self.stats = DPVOStats()
        self._depth0 = None
        self._last = np.eye(4)

    def _image(self, frame: RgbFrame) -> tuple[torch.Tensor, torch.Tensor]:
        h, w = self._size
        img = frame.image_rgb_u8
        if img.shape[0] < h or img.shape[1] < w:
            raise ShapeError(f"dpvo: frame {frame.index}: expected at least {w}x{h} pixels like F0, got "
                             f"{img.shape[1]}x{img.shape[0]}", expected=(h, w, 3), actual=img.shape)
        bgr = np.ascontiguousarray(img[:h, :w, ::-1].transpose(2, 0, 1))
        K = frame.intrinsics
        return torch.from_numpy(bgr), torch.tensor([K.fx, K.fy, K.cx, K.cy], dtype=torch.float32)

    def start(self, frame0: RgbFrame, depth0: DepthMap) -> OdometryResult:
        self.reset()
        H, W = frame0.image_rgb_u8.shape[:2]
        self._size = (H - H % 16, W - W % 16)
        if self._size[0] < 64 or self._size[1] < 64:
            raise ShapeError(f"dpvo: frames must be at least 64x64 pixels, got {W}x{H}", expected="(>=64, >=64, 3)",
                             actual=frame0.image_rgb_u8.shape)
        self._depth0 = np.asarray(depth0.depth_m, dtype=np.float64)[: self._size[0], : self._size[1]]
        self.tracker = DPVOTracker(self.net, self.cfg, self._size[0], self._size[1], self.device)
        img, K = self._image(frame0)
        self.tracker.track(frame0.timestamp_s, img, K)
        self.stats.frames = self.stats.kept = 1
        return OdometryResult(T_world_cam=np.eye(4), tracking_ok=True, timestamp_s=frame0.timestamp_s,
                              index=frame0.index, n_tracked=0)

    def _scale(self) -> float:
        tr = self.tracker
        assert tr is not None and self._depth0 is not None
        uv, rho = tr.frame0_patches()
        return metric_scale_from_patches(self._depth0, uv.cpu().numpy(), rho.cpu().numpy(), pool=4,
                                         band_m=self.cfg.scale_band_m, min_patches=self.cfg.scale_min_patches)

    def update(self, frame: RgbFrame) -> OdometryResult:
        tr = self.tracker
        if tr is None:
            raise RuntimeError("dpvo: update() before start()")
        img, K = self._image(frame)
        step = tr.track(frame.timestamp_s, img, K)
        st = self.stats
        st.frames += 1
        st.kept += int(step.accepted)
        st.keyframes, st.edges, st.initialized = tr.n, int(tr.ii.numel()), tr.initialized
        if tr.initialized and (not math.isfinite(st.scale_m_per_unit) or
                               (self.cfg.scale_mode == "f0_active" and tr.frame0_active())):
            st.scale_m_per_unit = self._scale()
        ok = tr.initialized and step.accepted and step.ba_ok and math.isfinite(st.scale_m_per_unit)
        if ok:
            T = se3_matrix(se3_inv(tr.current_pose().double())).cpu().numpy()
            T[:3, 3] *= st.scale_m_per_unit
            ok = bool(np.isfinite(T).all())
            if ok:
                self._last = T
        return OdometryResult(T_world_cam=self._last.copy(), tracking_ok=ok, timestamp_s=frame.timestamp_s,
                              index=frame.index, n_tracked=st.edges if ok else 0)
