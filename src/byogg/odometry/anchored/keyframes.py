"""Keyframes of the ``anchored`` odometer: when to add features, and new corners anchored on D0.

When the inliers fall below ``keyframe_min_tracks`` or below ``keyframe_min_fraction`` of the
count after the last keyframe, new corners are detected in the current frame, away from the
current tracks, and given 3D world positions on D0's surface (:class:`D0Surface`). New points
must see one smooth surface over the KLT window (``surface_check_px``): a corner on a silhouette
of the current view slides along the edge and is not a fixed 3D point. A new point inherits the
pose error of its keyframe (slow drift, no bundle adjustment).
"""

from __future__ import annotations

import cv2
import numpy as np
from numpy.typing import NDArray

from byogg.odometry.anchored.config import AnchoredConfig
from byogg.odometry.anchored.surface import D0Surface
from byogg.odometry.anchored.tracking import detect_corners, mask_border

__all__ = ["anchor_on_d0", "needs_keyframe", "new_anchored_features"]

F64 = NDArray[np.float64]


def needs_keyframe(n_tracks: int, n_after_keyframe: int, cfg: AnchoredConfig) -> bool:
    """Whether to add features with ``n_tracks`` inliers left and ``n_after_keyframe`` after the last keyframe."""
    return n_tracks < cfg.keyframe_min_tracks or n_tracks < cfg.keyframe_min_fraction * n_after_keyframe


def anchor_on_d0(uv: F64, surface: D0Surface, T_world_cam: F64, X_tracked: F64) -> F64:
    """World points (M, 3) of current pixels ``uv`` (M, 2) on D0 (NaN rows where none).

    The rays are searched between the depths (current camera) of the tracked points ``X_tracked``
    (K, 3) divided and multiplied by ``search_depth_factor``; none is found without a tracked point
    in front of the camera.
    """
    cfg = surface.config
    m = len(uv)
    zc = ((X_tracked - T_world_cam[:3, 3]) @ T_world_cam[:3, :3])[:, 2]
    zc = zc[zc > 0]
    if zc.size == 0:
        return np.full((m, 3), np.nan)
    z_lo = np.full(m, max(cfg.min_depth_m, float(zc.min()) / cfg.search_depth_factor))
    z_hi = np.full(m, min(cfg.max_depth_m, float(zc.max()) * cfg.search_depth_factor))
    return surface.raycast(uv, T_world_cam, z_lo, z_hi)


def new_anchored_features(
    gray: NDArray[np.uint8],
    pts: NDArray[np.float32],
    X_world: F64,
    T_world_cam: F64,
    surface: D0Surface,
) -> tuple[NDArray[np.float32], F64, int]:
    """Corners of ``gray`` away from the current tracks, anchored on D0.

    Args:
        gray: (H, W) current grey image.
        pts: (N, 2) current tracks, pixels.
        X_world: (N, 3) their world points.
        T_world_cam: (4, 4) current pose.
        surface: D0.

    Returns:
        (new pixels (M, 2), their world points (M, 3), corners detected before anchoring).
    """
    cfg = surface.config
    none = (np.zeros((0, 2), np.float32), np.zeros((0, 3)))
    n_room = cfg.max_features - len(pts)
    if n_room <= 0:
        return *none, 0
    mask = np.full(gray.shape, 255, np.uint8)
    mask_border(mask, cfg.border_px)
    r = max(1, int(round(cfg.min_feature_distance_px)))
    for u, v in np.rint(pts).astype(np.int64):
        cv2.circle(mask, (int(u), int(v)), r, 0, -1)
    new = detect_corners(gray, mask, n_room, cfg, pts)
    if len(new) == 0:
        return *none, 0
    X = anchor_on_d0(new.astype(np.float64), surface, T_world_cam, X_world)
    keep = np.all(np.isfinite(X), axis=1)
    if cfg.surface_check_px > 0 and keep.any():
        keep[keep] = surface.on_smooth_surface(new[keep].astype(np.float64), X[keep], T_world_cam)
    return new[keep], X[keep], len(new)
