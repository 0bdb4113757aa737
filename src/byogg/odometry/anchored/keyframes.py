"""Keyframes of the ``anchored`` odometer: when to add features, and new corners anchored on D0.

When the inliers fall below ``keyframe_min_tracks`` or below ``keyframe_min_fraction`` of the
count after the last keyframe, new corners are detected in the current frame, away from the
current tracks, and given 3D world positions on D0's surface (:class:`D0Surface`). New points
must see one smooth surface over the KLT window (``surface_check_px``): a corner on a silhouette
of the current view slides along the edge and is not a fixed 3D point. A new point inherits the
pose error of its keyframe (slow drift, no bundle adjustment), unless the keyframe map recognises it
as a point anchored before (:meth:`~byogg.odometry.anchored.relocalise.KeyframeMap.reobserve`).
"""

from __future__ import annotations

import cv2
import numpy as np
from numpy.typing import NDArray

from byogg.geometry.camera import Intrinsics
from byogg.odometry.anchored.config import AnchoredConfig
from byogg.odometry.anchored.surface import D0Surface
from byogg.odometry.anchored.tracking import detect_corners, mask_border

__all__ = ["anchor_new", "anchor_on_d0", "anchor_on_depth", "needs_keyframe", "new_anchored_features", "new_corners"]

F64 = NDArray[np.float64]


def needs_keyframe(n_tracks: int, n_after_keyframe: int, cfg: AnchoredConfig, frames_since: int = 1 << 30) -> bool:
    """Whether to add features with ``n_tracks`` inliers left, ``n_after_keyframe`` after the last keyframe,
    ``frames_since`` frames after it.

    The tracks falling below ``keyframe_min_fraction`` of the count after the last keyframe (they leave
    the view, KLT loses them) always calls for one; fewer than ``keyframe_min_tracks`` does so at most
    every ``keyframe_min_interval`` frames (a scene that holds fewer points would otherwise make every
    frame a keyframe), unless fewer than twice ``min_inliers`` remain.
    """
    if n_tracks < cfg.keyframe_min_fraction * n_after_keyframe or n_tracks < 2 * cfg.min_inliers:
        return True
    return n_tracks < cfg.keyframe_min_tracks and frames_since >= cfg.keyframe_min_interval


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


def new_corners(
    gray: NDArray[np.uint8], pts: NDArray[np.float32], cfg: AnchoredConfig, n_room: int | None = None
) -> NDArray[np.float32]:
    """Up to ``n_room`` (default ``max_features`` - N) corners (M, 2) of ``gray`` at least
    ``min_feature_distance_px`` from the current tracks ``pts`` (N, 2)."""
    if n_room is None:
        n_room = cfg.max_features - len(pts)
    if n_room <= 0:
        return np.zeros((0, 2), np.float32)
    mask = np.full(gray.shape, 255, np.uint8)
    mask_border(mask, cfg.border_px)
    r = max(1, int(round(cfg.min_feature_distance_px)))
    for u, v in np.rint(pts).astype(np.int64):
        cv2.circle(mask, (int(u), int(v)), r, 0, -1)
    return detect_corners(gray, mask, n_room, cfg, pts)


def anchor_new(new: NDArray[np.float32], X_tracked: F64, T_world_cam: F64, surface: D0Surface) -> tuple[NDArray[np.bool_], F64]:
    """Anchor new pixels (M, 2) on D0 with the current pose: (usable (M,), world points (M, 3), NaN where not).

    ``X_tracked`` (N, 3) are the tracked points (they bound the depths searched); a usable point must
    also see one smooth surface over the KLT window (``surface_check_px``).
    """
    cfg = surface.config
    X = anchor_on_d0(new.astype(np.float64), surface, T_world_cam, X_tracked)
    keep = np.all(np.isfinite(X), axis=1)
    if cfg.surface_check_px > 0 and keep.any():
        keep[keep] = surface.on_smooth_surface(new[keep].astype(np.float64), X[keep], T_world_cam)
    return keep, X


def anchor_on_depth(
    new: NDArray[np.float32], depth_m: NDArray[np.float32], T_world_cam: F64, K: Intrinsics, cfg: AnchoredConfig
) -> tuple[NDArray[np.bool_], F64]:
    """Anchor new pixels (M, 2) on the current frame's own depth (H, W), metres (0 or NaN = none).

    Returns:
        (usable (M,), world points (M, 3)): a pixel is usable where the depth in the window of side
        ``depth_edge_window_px`` around it is in range and its inverse depth is locally affine (as
        :func:`~byogg.odometry.anchored.surface.usable_depth`, evaluated only there).
    """
    h, w = depth_m.shape
    r = cfg.depth_edge_window_px // 2 + 1
    u = np.rint(new[:, 0]).astype(np.int64)
    v = np.rint(new[:, 1]).astype(np.int64)
    inside = (u >= r) & (u < w - r) & (v >= r) & (v < h - r)
    X = np.full((len(new), 3), np.nan)
    ok = np.zeros(len(new), bool)
    if not inside.any():
        return ok, X
    idx = np.flatnonzero(inside)
    dv, du = np.mgrid[-r : r + 1, -r : r + 1]
    win = depth_m[v[idx, None, None] + dv[None], u[idx, None, None] + du[None]].astype(np.float64)  # (M, 2r+1, 2r+1)
    valid = np.isfinite(win) & (win >= cfg.min_depth_m) & (win <= cfg.max_depth_m)
    inv = np.where(valid, 1.0 / np.where(valid, win, 1.0), 0.0)
    d2u = np.abs(inv[:, :, :-2] + inv[:, :, 2:] - 2.0 * inv[:, :, 1:-1])
    d2v = np.abs(inv[:, :-2, :] + inv[:, 2:, :] - 2.0 * inv[:, 1:-1, :])
    thr = cfg.depth_edge_rel * inv[:, r, r][:, None, None]
    smooth = (d2u[:, 1:-1, :] <= thr).all(axis=(1, 2)) & (d2v[:, :, 1:-1] <= thr).all(axis=(1, 2))
    good = valid.all(axis=(1, 2)) & smooth
    idx = idx[good]
    # Bilinear at the corner's sub-pixel position (the window around it is smooth and has depth).
    uf, vf = new[idx, 0].astype(np.float64), new[idx, 1].astype(np.float64)
    x0, y0 = np.floor(uf).astype(np.int64), np.floor(vf).astype(np.int64)
    ax, ay = uf - x0, vf - y0
    d = depth_m.astype(np.float64, copy=False)
    z = (d[y0, x0] * (1 - ax) + d[y0, x0 + 1] * ax) * (1 - ay) + (d[y0 + 1, x0] * (1 - ax) + d[y0 + 1, x0 + 1] * ax) * ay
    Xc = K.unproject(new[idx].astype(np.float64), z)
    X[idx] = Xc @ T_world_cam[:3, :3].T + T_world_cam[:3, 3]
    ok[idx] = True
    return ok, X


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
    new = new_corners(gray, pts, surface.config)
    if len(new) == 0:
        return np.zeros((0, 2), np.float32), np.zeros((0, 3)), 0
    keep, X = anchor_new(new, X_world, T_world_cam, surface)
    return new[keep], X[keep], len(new)
