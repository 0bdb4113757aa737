"""What the ``anchored`` odometer reports per frame (:class:`AnchoredStats`), and its internal results of a try."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

__all__ = ["AnchoredStats"]

F64 = NDArray[np.float64]


@dataclass(frozen=True, slots=True, kw_only=True)
class AnchoredStats:
    """Diagnostics of the last processed frame.

    Attributes:
        index: frame index.
        tracking_ok: whether the pose was accepted.
        reason: ``"ok"``, ``"ok_motion"`` (tracked from the constant-velocity prediction),
            ``"ok_prior"`` (few points, with the prediction as a prior), ``"ok_depth"`` (ICP of the
            frame's depth, ``frame_depth``), ``"icp"`` (ICP failed its gates),
            ``"relocalised"`` (found by ORB matches to the keyframe map), ``"start"``, ``"too_few_tracks"``, ``"pnp_failed"``, ``"too_few_inliers"``,
            ``"weak_consensus"``, ``"reprojection"`` or ``"jump"``.
        n_tracked: points that survived the first KLT pass and the forward-backward check.
        n_inliers: PnP inliers (the points kept for the next frame when ``tracking_ok``).
        reproj_rmse_px: inlier reprojection RMSE, pixels, scaled as for ``max_rmse_px`` (NaN when
            no pose was computed).
        n_from_f0: inliers whose 3D point was read from D0 at F0 (not added at a later keyframe).
        n_added: points added at this frame (a keyframe when > 0).
        n_keyframes: keyframes so far after F0.
        n_retracked: inliers recovered by guided re-tracking.
        n_support: first-pass tracks that agree with the RANSAC pose.
        n_followed: tracks followed by KLT (either pass) that the pose puts inside the image
            (the denominator of the ``min_inlier_fraction`` test).
        n_map_keyframes: keyframes in the relocalisation map.
        n_promoted: candidates triangulated at this frame (they are among the inliers of the next).
        n_candidates: corners without depth being tracked until they can be triangulated.
        deferred: upkeep steps this frame left for a later one to stay within its time budget
            (:meth:`~byogg.odometry.anchored.odometer.AnchoredOdometry.update_by`).
    """

    index: int
    tracking_ok: bool
    reason: str
    n_tracked: int
    n_inliers: int
    reproj_rmse_px: float
    n_from_f0: int
    n_added: int
    n_keyframes: int
    n_retracked: int = 0
    n_support: int = 0
    n_followed: int = 0
    n_map_keyframes: int = 0
    n_promoted: int = 0
    n_candidates: int = 0
    deferred: tuple[str, ...] = ()


@dataclass(frozen=True, slots=True)
class _Matches:
    """Tracks of one frame against a pose: positions, masks and the counts of the first pass."""

    p1: NDArray[np.float32]  # (N, 2) positions in the current frame
    good: NDArray[np.bool_]  # (N,) followed by KLT (either pass)
    inlier: NDArray[np.bool_]  # (N,) followed and within tolerance of the pose
    n_support: int
    n_retracked: int
    n_followed: int


@dataclass(frozen=True, slots=True)
class _Failure:
    """Why a try gave no pose, with the counts it got to."""

    reason: str
    n_tracked: int
    n_inl: int = 0
    rmse: float = math.nan
    n_support: int = 0
    n_followed: int = 0


@dataclass(frozen=True, slots=True, kw_only=False)
class _Tracked:
    """An accepted pose and the tracks that carry on: pixels (K, 2), world points (K, 3), point ids (K,)."""

    T: F64
    pts: NDArray[np.float32]
    X: F64
    ids: NDArray[np.int64]
    n_tracked: int
    rmse: float
    n_retracked: int
    n_support: int
    n_followed: int
    cand_uv: NDArray[np.float32]  # (C, 2) the candidates' pixels in this frame
    cand_ok: NDArray[np.bool_]  # (C,) followed by KLT
    reason: str = "ok"
