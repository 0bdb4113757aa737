"""Candidate points of the ``anchored`` odometer: corners D0 cannot anchor, triangulated once they show parallax.

D0 covers only what F0 saw. When the camera turns away from it (a handheld sweep over a room, the
far side of the target), corners on surfaces F0 did not see have no depth. Such corners are kept as
*candidates*: tracked by KLT (with the anchored points, in the same call), each with the ray of its
first observation (camera centre and direction, world frame, from the pose estimated then). Once
the angle between that ray and the current one exceeds ``min_parallax_deg``, the point is
triangulated (midpoint of the two rays) and, if it reprojects within ``candidate_max_px`` in both
views and lies in front of both cameras within the depth range, becomes an anchored point like
the others: metric, because the poses it was triangulated from are (they rest on D0's points).
Candidates that drift off their epipolar line by more than ``candidate_max_px`` are dropped.

Frames: world = camera frame of F0; poses are ``T_world_cam``; pixels ``(u, v) = (column, row)``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from byogg.geometry.camera import Intrinsics
from byogg.odometry.anchored.config import AnchoredConfig
from byogg.odometry.anchored.pose import project

__all__ = ["Candidates", "rays", "triangulate_midpoint"]

F64 = NDArray[np.float64]
F32 = NDArray[np.float32]


def rays(uv: F64, T_world_cam: F64, K: Intrinsics) -> F64:
    """(N, 3) unit world directions of the rays through pixels ``uv`` (N, 2) of a camera at ``T_world_cam``."""
    d = np.stack([(uv[:, 0] - K.cx) / K.fx, (uv[:, 1] - K.cy) / K.fy, np.ones(len(uv))], axis=1) @ T_world_cam[:3, :3].T
    return d / np.linalg.norm(d, axis=1, keepdims=True)


def triangulate_midpoint(c_a: F64, d_a: F64, c_b: F64, d_b: F64) -> tuple[F64, F64, F64]:
    """Midpoints (N, 3) of the closest points of rays ``c_a + s d_a`` and ``c_b + t d_b`` (unit directions), and s, t (N,).

    Parallel rays give NaN.
    """
    w = c_a - c_b
    b = np.einsum("ij,ij->i", d_a, d_b)
    d = np.einsum("ij,ij->i", d_a, w)
    e = np.einsum("ij,ij->i", d_b, w)
    den = 1.0 - b * b
    with np.errstate(divide="ignore", invalid="ignore"):
        s = np.where(den > 1e-12, (b * e - d) / den, np.nan)
        t = np.where(den > 1e-12, (e - b * d) / den, np.nan)
    X = 0.5 * ((c_a + s[:, None] * d_a) + (c_b + t[:, None] * d_b))
    return X, s, t


@dataclass
class Candidates:
    """Tracked corners without a 3D point yet: pixels in the last good frame and their first rays.

    Attributes:
        uv: (C, 2) float32 pixels in the last good frame.
        origin: (C, 3) camera centre of the first observation, world.
        direction: (C, 3) unit world direction of the first ray.
        uv_first: (C, 2) the first pixel.
        T_first: (C, 4, 4) the pose of the first observation.
    """

    uv: F32
    origin: F64
    direction: F64
    uv_first: F64
    T_first: F64

    @classmethod
    def empty(cls) -> Candidates:
        return cls(np.zeros((0, 2), np.float32), np.zeros((0, 3)), np.zeros((0, 3)), np.zeros((0, 2)), np.zeros((0, 4, 4)))

    def __len__(self) -> int:
        return len(self.uv)

    def subset(self, keep: NDArray[np.bool_] | NDArray[np.int64]) -> Candidates:
        return Candidates(self.uv[keep], self.origin[keep], self.direction[keep], self.uv_first[keep], self.T_first[keep])

    def add(self, uv: F32, T_world_cam: F64, K: Intrinsics, max_total: int) -> int:
        """Start candidates at pixels ``uv`` (M, 2) of the frame at ``T_world_cam`` (up to ``max_total`` in all)."""
        room = max(0, max_total - len(self))
        uv = np.asarray(uv, np.float32)[:room]
        if len(uv) == 0:
            return 0
        uv64 = uv.astype(np.float64)
        self.uv = np.concatenate([self.uv, uv])
        self.origin = np.concatenate([self.origin, np.repeat(T_world_cam[None, :3, 3], len(uv), axis=0)])
        self.direction = np.concatenate([self.direction, rays(uv64, T_world_cam, K)])
        self.uv_first = np.concatenate([self.uv_first, uv64])
        self.T_first = np.concatenate([self.T_first, np.repeat(T_world_cam[None], len(uv), axis=0)])
        return len(uv)

    def update(
        self, uv: F32, tracked: NDArray[np.bool_], T_world_cam: F64, K: Intrinsics, cfg: AnchoredConfig
    ) -> tuple[F32, F64]:
        """Advance to a new accepted frame: tracked pixels ``uv`` (C, 2), ``tracked`` (C,), its pose.

        Candidates that KLT lost, or that left their epipolar line, are dropped; those with enough
        parallax that triangulate well are removed and returned.

        Returns:
            (promoted pixels in the new frame (P, 2), their world points (P, 3)).
        """
        none = (np.zeros((0, 2), np.float32), np.zeros((0, 3)))
        if len(self) == 0:
            return none
        uv64 = uv.astype(np.float64)
        c_b = T_world_cam[:3, 3]
        d_b = rays(uv64, T_world_cam, K)
        X, s, t = triangulate_midpoint(self.origin, self.direction, np.broadcast_to(c_b, self.origin.shape), d_b)
        cos = np.clip(np.einsum("ij,ij->i", self.direction, d_b), -1.0, 1.0)
        parallax = np.degrees(np.arccos(cos))
        err_b = np.linalg.norm(project(T_world_cam, X, K) - uv64, axis=1)
        Xa = np.einsum("nji,nj->ni", self.T_first[:, :3, :3], X - self.T_first[:, :3, 3])  # first cameras' frames
        with np.errstate(divide="ignore", invalid="ignore"):
            za = np.where(Xa[:, 2] > 1e-9, Xa[:, 2], np.nan)
            uv_a = np.stack([K.fx * Xa[:, 0] / za + K.cx, K.fy * Xa[:, 1] / za + K.cy], axis=1)
        err_a = np.linalg.norm(uv_a - self.uv_first, axis=1)
        err = np.where(np.isfinite(err_a) & np.isfinite(err_b), np.maximum(err_a, err_b), np.inf)
        z = (X - c_b) @ T_world_cam[:3, 2]
        consistent = err <= cfg.candidate_max_px
        ready = (
            tracked
            & consistent
            & (parallax >= cfg.min_parallax_deg)
            & (s > 0)
            & (t > 0)
            & (z >= cfg.min_depth_m)
            & (z <= cfg.max_depth_m)
        )
        # Below the parallax threshold the midpoint still lies near both rays when the track is right;
        # a candidate whose rays miss each other by more than the tolerance slid on its texture.
        keep = tracked & consistent & ~ready
        promoted = (uv[ready].astype(np.float32), X[ready])
        self.uv = uv
        kept = self.subset(keep)
        self.uv, self.origin, self.direction, self.uv_first, self.T_first = (
            kept.uv, kept.origin, kept.direction, kept.uv_first, kept.T_first
        )
        return promoted
