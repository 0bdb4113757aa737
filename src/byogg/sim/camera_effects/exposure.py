"""The exposure in time: motion blur and rolling shutter from sub-frame renders along the camera's trajectory.

Row ``r`` of frame ``k`` (``H`` rows) integrates light over ``[c_r - e/2, c_r + e/2]`` with ``e`` the exposure
time and ``c_r = t_k + (r / (H - 1) - 1/2) * readout`` its centre (a global shutter has ``readout = 0``).
``t_k = k / fps`` is the frame's timestamp, at which ``poses.txt`` gives the camera pose: the middle of the
exposure of the middle row.

The frame is rendered at ``J`` sub-frame times spread evenly over the whole span
``t_k +- (readout + e) / 2``; each row is the time integral, over its exposure window, of the linear
interpolation between the sub-frames (in linear light), i.e. a weighted sum of the sub-frames with weights
:func:`row_weights`. ``J`` follows the image motion (:func:`image_motion_px`): sub-frames are at most
``subframe_step_px`` apart in the image (up to ``max_subframes``), so blur is a smooth streak, not copies.
With ``e = 0`` and ``readout = 0`` the frame is the single render at ``t_k``, the sharp frame.

Poses between frames come from :class:`PoseTrack`: a cubic spline through the frame positions and a
rotation spline (SciPy's ``CubicSpline`` and ``RotationSpline``, which keep the angular rate continuous)
through the frame orientations; before frame 0 and after the last frame the camera holds still.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray
from scipy.interpolate import CubicSpline
from scipy.spatial.transform import Rotation, RotationSpline

from byogg.errors import ShapeError
from byogg.geometry.camera import Intrinsics

__all__ = ["PoseTrack", "row_weights", "image_motion_px", "subframe_count"]

F64 = NDArray[np.float64]


class PoseTrack:
    """A continuous camera trajectory ``T_world_cam(t)`` through frame poses at ``t_k = k / fps``.

    Args:
        T_world_cams: (N, 4, 4) camera-to-world poses of the frames (any world frame the renderer uses).
        fps: frame rate.
    """

    def __init__(self, T_world_cams: F64, fps: float) -> None:
        T = np.asarray(T_world_cams, dtype=np.float64)
        if T.ndim != 3 or T.shape[1:] != (4, 4) or len(T) < 1:
            raise ShapeError(f"PoseTrack: expected (N, 4, 4) poses, got {T.shape}")
        self.T = T
        self.fps = float(fps)
        self.times = np.arange(len(T)) / self.fps
        if len(T) >= 2:
            self._pos = CubicSpline(self.times, T[:, :3, 3], axis=0)
            self._rot = RotationSpline(self.times, Rotation.from_matrix(T[:, :3, :3]))

    @property
    def t_end_s(self) -> float:
        return float(self.times[-1])

    def __call__(self, t_s: float) -> F64:
        """(4, 4) pose at time ``t_s``; exactly the frame's pose at a frame time."""
        k = t_s * self.fps
        kr = round(k)
        if abs(k - kr) < 1e-9 or len(self.T) == 1:
            return self.T[int(np.clip(kr, 0, len(self.T) - 1))].copy()
        t = float(np.clip(t_s, 0.0, self.t_end_s))
        out = np.eye(4)
        out[:3, :3] = self._rot(t).as_matrix()
        out[:3, 3] = self._pos(t)
        return out


def row_weights(n_rows: int, exposure_s: float, readout_s: float, n_sub: int) -> tuple[F64, F64]:
    """Sub-frame time offsets and each row's weights on them.

    Args:
        n_rows: image height H.
        exposure_s: exposure time e (>= 0).
        readout_s: rolling-shutter readout (>= 0).
        n_sub: number of sub-frames J (>= 1).

    Returns:
        ``(offsets_s (J,), weights (H, J))``: the sub-frame times relative to the frame time, and per row the
        weights (summing to 1) of the exact time integral of the sub-frames' linear interpolation over the row's
        exposure window.
    """
    half = 0.5 * (readout_s + exposure_s)
    if n_sub <= 1 or half <= 0.0:
        return np.zeros(1), np.ones((n_rows, 1))
    tau = np.linspace(-half, half, n_sub)
    step = tau[1] - tau[0]
    frac = np.arange(n_rows) / (n_rows - 1) - 0.5 if n_rows > 1 else np.zeros(1)
    c = frac * readout_s  # (H,) row centres

    def hats(x: F64) -> F64:  # (..., J) the linear-interpolation basis functions at x
        return np.maximum(0.0, 1.0 - np.abs(x[..., None] - tau) / step)

    if exposure_s <= 0.0:
        w = hats(c)
    else:
        a, b = (c - exposure_s / 2)[:, None], (c + exposure_s / 2)[:, None]
        pts = np.clip(np.concatenate([a, np.broadcast_to(tau, (n_rows, n_sub)), b], axis=1), a, b)  # sorted
        h = hats(pts)  # (H, J + 2, J); piecewise linear between the points: the trapezoid rule is exact
        w = (0.5 * (h[:, 1:] + h[:, :-1]) * np.diff(pts, axis=1)[..., None]).sum(1) / exposure_s
    return tau, w / w.sum(1, keepdims=True)


def image_motion_px(track: PoseTrack, t0_s: float, t1_s: float, K: Intrinsics, depth_m: NDArray | None = None,
                    *, nominal_depth_m: float = 0.3, n_probe: int = 5) -> float:
    """Path length in pixels, over ``[t0_s, t1_s]``, of the image points that move most (95th percentile).

    The points are the frame's surfaces at the middle time: ``depth_m`` (H, W) z-depth in metres (0 = none),
    sampled on a coarse grid, or a fronto-parallel plane at ``nominal_depth_m`` when it is None.
    """
    H, W = K.height_px, K.width_px
    step = max(1, min(H, W) // 24)
    v, u = np.mgrid[step // 2:H:step, step // 2:W:step]
    if depth_m is not None:
        z = np.asarray(depth_m, np.float64)[v, u]
        keep = z > 0
        u, v, z = u[keep], v[keep], z[keep]
        if z.size == 0:
            z, u, v = np.full(1, nominal_depth_m), np.array([W // 2]), np.array([H // 2])
    else:
        u, v = u.ravel(), v.ravel()
        z = np.full(u.shape, nominal_depth_m)
    p_cam = K.unproject(np.stack([u, v], 1).astype(np.float64), z)
    T_mid = track(0.5 * (t0_s + t1_s))
    p_w = p_cam @ T_mid[:3, :3].T + T_mid[:3, 3]
    uvs = []
    for t in np.linspace(t0_s, t1_s, n_probe):
        T = track(float(t))
        pc = (p_w - T[:3, 3]) @ T[:3, :3]
        zc = np.maximum(pc[:, 2], 1e-4)
        uvs.append(np.stack([K.fx * pc[:, 0] / zc + K.cx, K.fy * pc[:, 1] / zc + K.cy], 1))
    path = sum(np.linalg.norm(b - a, axis=1) for a, b in zip(uvs[:-1], uvs[1:], strict=True))
    return float(np.percentile(path, 95))


def subframe_count(motion_px: float, step_px: float, max_subframes: int) -> int:
    """Sub-frames so that neighbours are at most ``step_px`` apart in the image: ``ceil(motion / step) + 1``,
    1 for a still camera, at most ``max_subframes``."""
    if motion_px <= 0.25 * step_px:
        return 1
    return int(min(max_subframes, int(np.ceil(motion_px / step_px)) + 1))
