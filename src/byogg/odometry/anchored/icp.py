"""Depth-only fallback of the ``anchored`` odometer with ``frame_depth``: projective point-to-plane ICP.

When the image gives too few points (a plain box, a wood grain that is all edges, the target filling
the view) but the frame has depth, the geometry still holds the pose: the current frame's depth,
subsampled every ``icp_step_px`` pixels, is aligned to the last good frame's depth by point-to-plane
ICP with projective data association (each point looks up the target vertex and normal at the pixel
it projects to; Chen and Medioni's error, the association of KinectFusion). Gauss-Newton with a
small damping toward the initial pose keeps the directions a single plane does not constrain (its
in-plane motion) where the motion prior put them.

Written here (numpy, a few ms at 160x120) because OpenCV's and Open3D's RGB-D odometry are a
dependency or ten times the cost away, and only this narrow use is needed.

Frames: ``T_tgt_src`` maps points of the source (current) camera into the target (last good) camera.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from byogg.geometry.camera import Intrinsics
from byogg.geometry.se3 import se3_exp
from byogg.odometry.anchored.config import AnchoredConfig

__all__ = ["DepthGrid", "depth_motion", "icp_point_to_plane"]

F64 = NDArray[np.float64]


@dataclass(frozen=True, slots=True, eq=False)
class DepthGrid:
    """A depth image subsampled every ``step`` pixels: vertices and normals in its camera frame.

    Attributes:
        step: the subsampling, pixels.
        vertices: (h, w, 3) camera-frame points (NaN where no depth).
        normals: (h, w, 3) unit normals facing the camera (NaN where not defined).
    """

    step: int
    vertices: F64
    normals: F64

    @classmethod
    def from_depth(cls, depth_m: NDArray[np.float32], K: Intrinsics, step: int, min_m: float, max_m: float) -> DepthGrid:
        """Vertices of every ``step``-th pixel of ``depth_m`` (H, W), metres (out of range = none), and normals
        from the cross product of the neighbouring vertices' differences."""
        d = depth_m[::step, ::step].astype(np.float64)
        d = np.where(np.isfinite(d) & (d >= min_m) & (d <= max_m), d, np.nan)
        v, u = np.mgrid[0 : d.shape[0], 0 : d.shape[1]] * step
        V = np.stack([(u - K.cx) / K.fx * d, (v - K.cy) / K.fy * d, d], axis=-1)
        N = np.full_like(V, np.nan)
        du = V[1:-1, 2:] - V[1:-1, :-2]
        dv = V[2:, 1:-1] - V[:-2, 1:-1]
        n = np.cross(du, dv)
        norm = np.linalg.norm(n, axis=-1, keepdims=True)
        with np.errstate(invalid="ignore", divide="ignore"):
            n = n / norm
        n = np.where(np.sum(n * V[1:-1, 1:-1], axis=-1, keepdims=True) > 0, -n, n)  # face the camera
        N[1:-1, 1:-1] = n
        return cls(step, V, N)

    def points(self) -> F64:
        """(M, 3) the valid vertices."""
        P = self.vertices.reshape(-1, 3)
        return P[np.isfinite(P).all(axis=1)]


def icp_point_to_plane(
    src: F64,
    target: DepthGrid,
    K: Intrinsics,
    T_init: F64,
    max_dist_m: float,
    iterations: int = 12,
    damping: float = 1e-3,
) -> tuple[F64, int, float]:
    """Align source points (N, 3) (camera frame) to ``target``: (``T_tgt_src`` (4, 4), pairs, RMSE in metres).

    Each iteration pairs every transformed source point with the target vertex at the pixel it projects
    to (kept within ``max_dist_m`` and where the target has a normal), then takes a Gauss-Newton step on
    the point-to-plane errors, damped by ``damping`` times the mean diagonal toward no change.
    """
    T = np.array(T_init, dtype=np.float64)
    h, w = target.vertices.shape[:2]
    s = target.step
    n_pairs, rmse = 0, np.inf
    for _ in range(iterations):
        p = src @ T[:3, :3].T + T[:3, 3]
        z = p[:, 2]
        front = z > 1e-6
        u = np.rint((K.fx * p[:, 0] / np.where(front, z, 1.0) + K.cx) / s).astype(np.int64)
        v = np.rint((K.fy * p[:, 1] / np.where(front, z, 1.0) + K.cy) / s).astype(np.int64)
        ok = front & (u >= 0) & (u < w) & (v >= 0) & (v < h)
        idx = np.flatnonzero(ok)
        q = target.vertices[v[idx], u[idx]]
        nq = target.normals[v[idx], u[idx]]
        good = np.isfinite(q).all(axis=1) & np.isfinite(nq).all(axis=1)
        idx, q, nq = idx[good], q[good], nq[good]
        pi = p[idx]
        close = np.linalg.norm(pi - q, axis=1) < max_dist_m
        pi, q, nq = pi[close], q[close], nq[close]
        n_pairs = len(pi)
        if n_pairs < 6:
            return T, n_pairs, np.inf
        r = np.einsum("ij,ij->i", nq, pi - q)
        rmse = float(np.sqrt(np.mean(r**2)))
        J = np.concatenate([nq, np.cross(pi, nq)], axis=1)  # d r / d (v, omega) for T <- exp(delta) T
        H = J.T @ J
        H += damping * float(np.trace(H)) / 6.0 * np.eye(6)
        delta = -np.linalg.solve(H, J.T @ r)
        T = se3_exp(delta) @ T
        if float(np.linalg.norm(delta)) < 1e-7:
            break
    return T, n_pairs, rmse


def depth_motion(
    depth_cur: NDArray[np.float32], depth_prev: NDArray[np.float32], T_prev_cur_init: F64, K: Intrinsics,
    cfg: AnchoredConfig,
) -> tuple[F64, int, float] | str:
    """``T_prev_cur`` (4, 4) by ICP of the current depth on the previous one, with its pairs and RMSE, or why not.

    Gates: at least 100 current points (every ``icp_step_px``), pairs for ``icp_min_fraction`` of them,
    a point-to-plane RMSE within three depth standard deviations (``depth_sigma_m`` +
    ``depth_sigma_per_m2`` z^2) at their median depth.
    """
    src = DepthGrid.from_depth(depth_cur, K, cfg.icp_step_px, cfg.min_depth_m, cfg.max_depth_m).points()
    if len(src) < 100:
        return "too few depth points"
    target = DepthGrid.from_depth(depth_prev, K, cfg.icp_step_px, cfg.min_depth_m, cfg.max_depth_m)
    T, n_pairs, rmse = icp_point_to_plane(src, target, K, T_prev_cur_init, cfg.icp_max_dist_m)
    z = float(np.median(src[:, 2]))
    if n_pairs < cfg.icp_min_fraction * len(src) or not rmse <= 3.0 * (cfg.depth_sigma_m + cfg.depth_sigma_per_m2 * z * z):
        return "poor fit"
    return T, n_pairs, rmse
