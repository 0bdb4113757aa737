"""The camera simulator: one sequence's frames through the exposure, the lens, the sensor and the camera's ISP."""

from __future__ import annotations

from collections.abc import Callable
from collections.abc import Sequence as Seq
from typing import Any

import numpy as np
from numpy.typing import NDArray

from byogg.errors import ConfigError, ShapeError
from byogg.geometry.camera import Intrinsics
from byogg.sim.camera_effects.config import DRIFT_TAU_S, CameraParams
from byogg.sim.camera_effects.exposure import PoseTrack, image_motion_px, row_weights, subframe_count
from byogg.sim.camera_effects.sensor import (
    AutoExposure,
    AutoWhiteBalance,
    decode_render,
    encode,
    jpeg_roundtrip,
    metering_weights,
    sensor_noise,
    vignetting_map,
)

__all__ = ["RenderFn", "CameraSimulator"]

F32 = NDArray[np.float32]
F64 = NDArray[np.float64]
U8 = NDArray[np.uint8]

#: ``render(T_world_cam) -> rgb``: the renderer's sharp frame of an ideal camera at a pose. ``T_world_cam`` is a
#: (4, 4) float64 camera-to-world pose of the OpenCV camera (x right, y down, z forward; metres) in the world
#: frame of the poses given to :class:`CameraSimulator`; ``rgb`` is (H, W, 3) uint8, display-referred (gamma
#: 2.2), at the simulator's intrinsics. It may be called many times per frame, at poses between frames.
RenderFn = Callable[[F64], U8]

_LUMA = np.array([0.2126, 0.7152, 0.0722], np.float32)


def _seed_sequence(seed: int | Seq[int] | np.random.SeedSequence) -> np.random.SeedSequence:
    if isinstance(seed, np.random.SeedSequence):
        return seed
    ent = [int(seed)] if np.isscalar(seed) else [int(s) for s in seed]
    return np.random.SeedSequence(ent)


class CameraSimulator:
    """Makes a sequence's frames as a real camera would, from a renderer's sharp frames.

    Frames must be made in order (0, 1, 2, ...): the auto-exposure and the white balance follow the frames
    already made. Deterministic: the same params, poses and seed give the same bytes.

    Args:
        params: the camera (:class:`CameraParams`).
        intrinsics: the image size and K of the renders.
        T_world_cams: (N, 4, 4) the frames' camera poses at ``t_k = k / fps``, in the renderer's world frame.
        fps: frame rate.
        seed: the noise and drift seed (an int, ints, or a ``numpy.random.SeedSequence``).

    Example:
        >>> # cam = CameraSimulator(params, K, T_world_cams, 30.0, seed=(7, 0))
        >>> # rgb_k = cam.frame(k, render, depth_m=depth_k)   # for k = 0, 1, ...
    """

    def __init__(self, params: CameraParams, intrinsics: Intrinsics, T_world_cams: F64, fps: float,
                 seed: int | Seq[int] | np.random.SeedSequence) -> None:
        if not isinstance(params, CameraParams):
            raise ConfigError(f"camera params: expected CameraParams, got {type(params).__name__}")
        params.check_fps(fps)
        self.params = params
        self.K = intrinsics
        self.fps = float(fps)
        self.track = PoseTrack(T_world_cams, fps)
        self._ss = _seed_sequence(seed)
        self._ctrl_rng = np.random.default_rng(self._child(0))
        H, W = intrinsics.height_px, intrinsics.width_px
        self._vignette = vignetting_map(intrinsics, params.vignetting)[..., None]
        self._meter = metering_weights(H, W)
        self._weights: dict[int, tuple[F64, F32]] = {}
        dt = 1.0 / self.fps
        self._ae = AutoExposure(params.ae_target, params.ae_rate, params.ae_delay_frames, params.ae_drift,
                                params.ae_gain_range, dt, DRIFT_TAU_S)
        self._awb = AutoWhiteBalance(params.wb_rate, params.wb_drift, dt, DRIFT_TAU_S)
        self._next = 0
        self.records: list[dict[str, Any]] = []

    @property
    def n_frames(self) -> int:
        return len(self.track.T)

    def _child(self, *key: int) -> np.random.SeedSequence:
        return np.random.SeedSequence(self._ss.entropy, spawn_key=(*self._ss.spawn_key, *key))

    def _row_weights(self, n_sub: int) -> tuple[F64, F32]:
        if n_sub not in self._weights:
            tau, w = row_weights(self.K.height_px, self.params.exposure_s, self.params.readout_s, n_sub)
            self._weights[n_sub] = (tau, w.astype(np.float32))
        return self._weights[n_sub]

    def _expose(self, k: int, render: RenderFn, depth_m: NDArray | None, sharp_rgb: U8 | None) -> tuple[F32, int, float]:
        """Linear light integrated over each row's exposure -> (image, sub-frames, image motion px)."""
        p = self.params
        t_k = k / self.fps
        half = 0.5 * (p.exposure_s + p.readout_s)
        motion = image_motion_px(self.track, t_k - half, t_k + half, self.K, depth_m) if half > 0 else 0.0
        n_sub = subframe_count(motion, p.subframe_step_px, p.max_subframes)
        tau, w = self._row_weights(n_sub)
        acc: F32 | None = None
        for j, dt in enumerate(tau):
            if dt == 0.0 and sharp_rgb is not None:
                rgb = sharp_rgb
            else:
                rgb = render(self.track(t_k + float(dt)))
            self._check_shape(rgb)
            lin = decode_render(rgb)
            if n_sub == 1:
                return lin, 1, motion
            lin *= w[:, j, None, None]
            acc = lin if acc is None else acc + lin
        assert acc is not None
        return acc, n_sub, motion

    def _check_shape(self, rgb: U8) -> None:
        shape = (self.K.height_px, self.K.width_px, 3)
        if rgb.shape != shape or rgb.dtype != np.uint8:
            raise ShapeError(f"camera effects: render returned {rgb.dtype} {rgb.shape}, expected uint8 {shape}")

    def frame(self, k: int, render: RenderFn, *, depth_m: NDArray | None = None,
              sharp_rgb: U8 | None = None) -> U8:
        """Frame ``k`` as the camera outputs it, (H, W, 3) uint8 RGB.

        Args:
            k: the frame index (the next one: 0, 1, ...).
            render: the renderer (:data:`RenderFn`).
            depth_m: (H, W) z-depth of the sharp frame in metres (0 = none), to size the sub-frame step from the
                image motion of the frame's own surfaces; None assumes a plane 0.3 m ahead.
            sharp_rgb: the sharp render at frame ``k``'s pose when the caller has it (saves that render).
        """
        if k != self._next:
            raise ConfigError(f"camera effects: frames are made in order, expected frame {self._next}, got {k}")
        if k >= self.n_frames:
            raise ConfigError(f"camera effects: frame {k} is past the last pose ({self.n_frames} poses)")
        p = self.params
        lin, n_sub, motion = self._expose(k, render, depth_m, sharp_rgb)
        lin *= self._vignette
        if k == 0:
            means = self._means(lin)
            self._awb.start(means, p.wb_init_log_error)
            wb0 = self._awb.gains() if p.auto_white_balance else np.ones(3)
            self._ae.start(float(_LUMA @ (means * wb0)), p.ae_init_log_error)
        gain = self._ae.gain() if p.auto_exposure else 1.0
        raw = sensor_noise(lin, np.random.default_rng(self._child(1, k)), full_well_e=p.full_well_e,
                           read_noise_e=p.read_noise_e, gain=gain)
        wb = self._awb.gains() if p.auto_white_balance else np.ones(3)
        out = raw if not p.auto_white_balance else np.clip(raw * wb.astype(np.float32), 0.0, 1.0)
        rgb = encode(out, p.gamma)
        if p.jpeg_quality is not None:
            rgb = jpeg_roundtrip(rgb, p.jpeg_quality)
        raw_means = self._means(raw)
        metered = float(_LUMA @ self._means(out))
        if p.auto_exposure:
            self._ae.update(metered, self._ctrl_rng)
        if p.auto_white_balance:
            self._awb.update(raw_means, self._ctrl_rng)
        self.records.append({"frame": k, "subframes": n_sub, "motion_px": motion, "gain": gain,
                             "wb_gains": wb.tolist(), "metered_mean": metered})
        self._next += 1
        return rgb

    def _means(self, img: F32) -> F64:
        """(3,) centre-weighted channel means."""
        return np.einsum("hw,hwc->c", self._meter, img, dtype=np.float64)
