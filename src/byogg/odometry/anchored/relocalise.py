"""Keyframe map of the ``anchored`` odometer: ORB descriptors of anchored points, to find them again.

Each map keyframe keeps the ORB descriptors (OpenCV's ``ORB``, rotation-steered BRIEF) of its
tracked inlier points; every point has an id and one world position on D0 (the one it was
anchored with), however many keyframes hold a descriptor of it. The map serves twice:

* **re-acquisition** (:meth:`KeyframeMap.relocalise`): when KLT cannot follow (a blurred or blank
  frame, a jump after dropped frames, a long loss), the current frame's corners (the odometer's own
  detector, so that they fall where the map's points were detected; at full and half resolution,
  as the camera may be nearer than at the keyframe) get ORB descriptors, are matched to the map by
  Hamming distance with Lowe's ratio test (against the best match of *another* point), and the
  pose comes from PnP-RANSAC on those 2D-3D matches;
* **re-observation** (:meth:`KeyframeMap.reobserve`): at a keyframe, the points of the map keyframe
  nearest in viewpoint (F0 while the camera is near it) that the pose puts in view are tracked again by KLT from that keyframe's
  image (starting where the pose projects them) and keep their id and world position. A point
  that F0 anchored keeps D0's exact position however often KLT loses it, so the pose does not
  inherit the error of a new ray cast each time (drift).

Why ORB descriptors: binary (fast matching), steered for in-plane rotation, in OpenCV (no new
dependency); ORB's own FAST keypoints are not used, because they do not fall on the odometer's
Shi-Tomasi corners, whose descriptors the map holds. The map points' orientation is the intensity
centroid angle (ORB's own definition) computed here at the tracked pixels, because
``ORB.compute`` keeps the angle of keypoints it is given.

The map keeps F0 and up to ``map_keyframes - 1`` later keyframes (the oldest later one goes
first); a keyframe is added when the pose has moved from every map keyframe by more than
``map_min_baseline`` times the median depth of its points, or rotated by more than
``map_min_rotation_deg``.

Frames: world = camera frame of F0; poses are ``T_world_cam``; pixels ``(u, v) = (column, row)``.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np
from numpy.typing import NDArray

from byogg.geometry.camera import Intrinsics
from byogg.geometry.se3 import so3_log
from byogg.odometry.anchored.config import AnchoredConfig
from byogg.odometry.anchored.pose import refine_pose, residual_px, tolerance_px
from byogg.odometry.anchored.results import _Failure, _Tracked
from byogg.odometry.anchored.tracking import detect_corners, mask_border, track_klt

__all__ = ["KeyframeMap", "MapKeyframe", "Relocalisation", "checked_relocalisation", "hamming", "ic_angles"]

F64 = NDArray[np.float64]
I64 = NDArray[np.int64]
U8 = NDArray[np.uint8]

_PATCH = 31  # ORB's patch size (pixels); the orientation uses the disc of radius _PATCH // 2
_R = _PATCH // 2
_dv, _du = np.mgrid[-_R : _R + 1, -_R : _R + 1]
_DISC = _du**2 + _dv**2 <= _R * _R
_DU, _DV = _du[_DISC].astype(np.int64), _dv[_DISC].astype(np.int64)
_POPCOUNT = np.array([bin(i).count("1") for i in range(256)], np.uint8)
_MAX_HAMMING = 64  # of 256 bits: a larger distance is no match


def ic_angles(gray: U8, uv: NDArray[np.float32]) -> NDArray[np.float32]:
    """(N,) ORB orientation (degrees in [0, 360)) of the intensity centroid in a disc at pixels ``uv`` (N, 2).

    Pixels closer than the disc radius to the border get 0 (ORB drops such keypoints anyway).
    """
    h, w = gray.shape
    u = np.rint(uv[:, 0]).astype(np.int64)
    v = np.rint(uv[:, 1]).astype(np.int64)
    inside = (u >= _R) & (u < w - _R) & (v >= _R) & (v < h - _R)
    out = np.zeros(len(uv), np.float32)
    if inside.any():
        vals = gray[v[inside, None] + _DV[None], u[inside, None] + _DU[None]].astype(np.float32)
        m10 = vals @ _DU.astype(np.float32)
        m01 = vals @ _DV.astype(np.float32)
        out[inside] = np.degrees(np.arctan2(m01, m10)) % 360.0
    return out


def hamming(a: U8, b: U8) -> NDArray[np.int64]:
    """(N,) Hamming distances between rows of two (N, 32) uint8 descriptor arrays."""
    return _POPCOUNT[np.bitwise_xor(a, b)].sum(axis=1, dtype=np.int64)


@dataclass(frozen=True, slots=True, eq=False)
class MapKeyframe:
    """One keyframe of the map.

    Attributes:
        index: frame index.
        T_world_cam: (4, 4) its pose.
        ids: (M,) ids of its points.
        descriptors: (M, 32) uint8 their ORB descriptors in this keyframe.
        depth_m: median depth of the points in this keyframe's camera, metres.
        gray: (H, W) its grey image (the templates of re-observation).
        uv: (M, 2) float32 the points' pixels in it.
    """

    index: int
    T_world_cam: F64
    ids: I64
    descriptors: U8
    depth_m: float
    gray: U8
    uv: NDArray[np.float32]


@dataclass(frozen=True, slots=True)
class Relocalisation:
    """A pose found by matching against the map.

    Attributes:
        T_world_cam: (4, 4) the pose.
        uv: (K, 2) float32 the inlier pixels in the current frame.
        X_world: (K, 3) their world points.
        ids: (K,) their point ids.
        n_matches: ratio-test matches before RANSAC.
    """

    T_world_cam: F64
    uv: NDArray[np.float32]
    X_world: F64
    ids: I64
    n_matches: int


class KeyframeMap:
    """Keyframes with ORB descriptors of their anchored points (see the module docstring)."""

    def __init__(self, config: AnchoredConfig) -> None:
        self.config = config
        self._orb_points = cv2.ORB_create(edgeThreshold=_R + 1, patchSize=_PATCH)
        self._matcher = cv2.BFMatcher(cv2.NORM_HAMMING)
        self.reset()

    def reset(self) -> None:
        self.keyframes: list[MapKeyframe] = []
        self._X: dict[int, F64] = {}  # point id -> world point (the one it was anchored with)
        self._rows: tuple[I64, U8, F64] | None = None  # all (ids, descriptors, points), cached

    # -- building ----------------------------------------------------------------------------

    def describe(self, gray: U8, uv: NDArray[np.float32]) -> tuple[I64, U8]:
        """ORB descriptors at pixels ``uv`` (N, 2): (indices into ``uv`` that have one (M,), (M, 32))."""
        if len(uv) == 0:
            return np.zeros(0, np.int64), np.zeros((0, 32), np.uint8)
        angles = ic_angles(gray, uv)
        kps = [
            cv2.KeyPoint(float(p[0]), float(p[1]), float(_PATCH), float(a), 0.0, 0, k)
            for k, (p, a) in enumerate(zip(uv, angles, strict=True))
        ]
        kps, desc = self._orb_points.compute(gray, kps)
        if desc is None or not kps:
            return np.zeros(0, np.int64), np.zeros((0, 32), np.uint8)
        return np.array([k.class_id for k in kps], np.int64), desc

    def wants(self, T_world_cam: F64) -> bool:
        """Whether a keyframe at ``T_world_cam`` would see the scene from a new enough viewpoint."""
        cfg = self.config
        for kf in self.keyframes:
            dR = kf.T_world_cam[:3, :3].T @ T_world_cam[:3, :3]
            rot = float(np.degrees(np.linalg.norm(so3_log(dR))))
            dist = float(np.linalg.norm(T_world_cam[:3, 3] - kf.T_world_cam[:3, 3]))
            if rot <= cfg.map_min_rotation_deg and dist <= cfg.map_min_baseline * kf.depth_m:
                return False
        return True

    def add(
        self, index: int, gray: U8, uv: NDArray[np.float32], X_world: F64, ids: I64, T_world_cam: F64
    ) -> bool:
        """Add a keyframe from its tracked points: pixels ``uv`` (N, 2), world points (N, 3), ids (N,).

        Returns:
            Whether it was added (it needs ``min_inliers`` points with descriptors).
        """
        keep, desc = self.describe(gray, uv)
        if len(keep) < self.config.min_inliers:
            return False
        X = np.asarray(X_world, np.float64)[keep]
        z = (X - T_world_cam[:3, 3]) @ T_world_cam[:3, 2]
        kf = MapKeyframe(
            index, np.array(T_world_cam, np.float64), np.asarray(ids)[keep], desc, float(np.median(z)), gray,
            np.asarray(uv, np.float32)[keep],
        )
        for i, x in zip(kf.ids.tolist(), X, strict=True):
            self._X.setdefault(i, x)
        if len(self.keyframes) >= self.config.map_keyframes:
            del self.keyframes[1]  # F0 stays
            alive = set(np.concatenate([k.ids for k in self.keyframes + [kf]]).tolist())
            self._X = {i: x for i, x in self._X.items() if i in alive}
        self.keyframes.append(kf)
        self._rows = None
        return True

    def points(self, ids: I64) -> F64:
        """(M, 3) world points of map point ``ids`` (M,)."""
        return np.stack([self._X[i] for i in np.asarray(ids).tolist()]) if len(ids) else np.zeros((0, 3))

    def _all_rows(self) -> tuple[I64, U8, F64]:
        if self._rows is None:
            ids = np.concatenate([kf.ids for kf in self.keyframes])
            desc = np.concatenate([kf.descriptors for kf in self.keyframes])
            X = np.stack([self._X[i] for i in ids.tolist()]) if len(ids) else np.zeros((0, 3))
            self._rows = (ids, desc, X)
        return self._rows

    # -- using -------------------------------------------------------------------------------

    def nearest(self, T_world_cam: F64) -> int:
        """Index of the map keyframe nearest to ``T_world_cam`` (distance over its points' depth, plus rotation in radians)."""
        best, arg = np.inf, 0
        for k, kf in enumerate(self.keyframes):
            rot = float(np.linalg.norm(so3_log(kf.T_world_cam[:3, :3].T @ T_world_cam[:3, :3])))
            d = float(np.linalg.norm(T_world_cam[:3, 3] - kf.T_world_cam[:3, 3])) / max(kf.depth_m, 1e-6) + rot
            if d < best:
                best, arg = d, k
        return arg

    def reobserve(
        self, gray: U8, T_world_cam: F64, K: Intrinsics, exclude: I64, keyframe: int = 0
    ) -> tuple[NDArray[np.float32], I64]:
        """Points of map keyframe ``keyframe`` (default F0) found again in the current frame by KLT.

        Each point not in ``exclude`` (ids tracked now) that the pose ``T_world_cam`` puts in view is
        tracked from its pixel in the keyframe's image, starting where the pose projects it
        (``reobserve_levels`` pyramid levels above the image), checked backward as every track, and
        kept when its ORB descriptor there is within ``_MAX_HAMMING`` of the keyframe's.

        Returns:
            (their pixels in the current frame (M, 2), their ids (M,)).
        """
        cfg = self.config
        none = (np.zeros((0, 2), np.float32), np.zeros(0, np.int64))
        if keyframe >= len(self.keyframes):
            return none
        kf = self.keyframes[keyframe]
        sel = np.flatnonzero(~np.isin(kf.ids, exclude))
        if sel.size == 0:
            return none
        X = self.points(kf.ids[sel])
        Xc = (X - T_world_cam[:3, 3]) @ T_world_cam[:3, :3]
        front = Xc[:, 2] > cfg.min_depth_m
        sel, Xc = sel[front], Xc[front]
        pred = np.stack([K.fx * Xc[:, 0] / Xc[:, 2] + K.cx, K.fy * Xc[:, 1] / Xc[:, 2] + K.cy], axis=1)
        b = _R + 1
        inside = (pred[:, 0] >= b) & (pred[:, 0] <= K.width_px - 1 - b) & (pred[:, 1] >= b) & (pred[:, 1] <= K.height_px - 1 - b)
        sel, pred = sel[inside], pred[inside]
        if sel.size == 0:
            return none
        p1, good = track_klt(kf.gray, gray, kf.uv[sel], pred, cfg.reobserve_levels, K, cfg)
        sel, p1 = sel[good], p1[good]
        if sel.size == 0:
            return none
        keep, desc = self.describe(gray, p1)
        close = hamming(desc, kf.descriptors[sel[keep]]) <= _MAX_HAMMING
        keep = keep[close]
        return p1[keep].astype(np.float32), kf.ids[sel[keep]]

    def _query_features(self, gray: U8) -> tuple[NDArray[np.float32], U8]:
        """Corners of the whole frame (the odometer's detector, at full and half resolution) and their
        ORB descriptors: (pixels (Q, 2) of the full image, (Q, 32))."""
        cfg = self.config
        uvs, descs = [], []
        img, scale = gray, 1.0
        for _level in range(cfg.reloc_levels):
            mask = np.full(img.shape, 255, np.uint8)
            mask_border(mask, _R + 1)
            uv = detect_corners(img, mask, cfg.reloc_features, cfg)
            keep, d = self.describe(img, uv)
            uvs.append(uv[keep] * scale + 0.5 * (scale - 1.0))
            descs.append(d)
            img = cv2.resize(img, (img.shape[1] // 2, img.shape[0] // 2), interpolation=cv2.INTER_AREA)
            scale *= 2.0
        return np.concatenate(uvs).astype(np.float32), np.concatenate(descs)

    def relocalise(self, gray: U8, K: Intrinsics) -> Relocalisation | None:
        """The current frame's pose from ORB matches to the map, or None.

        A pose needs ``reloc_min_inliers`` PnP-RANSAC inliers (within ``reloc_reproj_px``) that are
        also at least ``reloc_min_inlier_ratio`` of the ratio-test matches.
        """
        cfg = self.config
        if not self.keyframes:
            return None
        quv, qdesc = self._query_features(gray)
        if len(quv) < cfg.reloc_min_inliers:
            return None
        ids, desc, _ = self._all_rows()
        k = min(4, len(ids))
        qi, pid, dist = [], [], []
        for m in self._matcher.knnMatch(qdesc, desc, k=k):
            for c in m:  # every candidate: _best_unique applies the ratio test across different points
                qi.append(c.queryIdx)
                pid.append(int(ids[c.trainIdx]))
                dist.append(int(c.distance))
        q, p = _best_unique(np.array(qi, np.int64), np.array(pid, np.int64), np.array(dist, np.int64), cfg.reloc_ratio)
        if len(q) < cfg.reloc_min_inliers:
            return None
        uv = quv[q].astype(np.float64)
        X = np.stack([self._X[i] for i in p.tolist()])
        try:
            ok, rvec, tvec, inl = cv2.solvePnPRansac(
                X,
                uv,
                K.K_px,
                None,
                iterationsCount=cfg.reloc_iterations,
                reprojectionError=cfg.reloc_reproj_px,
                confidence=0.999,
                flags=cv2.SOLVEPNP_EPNP,
            )
        except cv2.error:
            return None
        if not ok or inl is None or len(inl) < max(cfg.reloc_min_inliers, cfg.reloc_min_inlier_ratio * len(q)):
            return None
        inl = inl.ravel()
        rvec, tvec = cv2.solvePnPRefineLM(X[inl], uv[inl], K.K_px, None, rvec, tvec)
        R_cw, _ = cv2.Rodrigues(rvec)
        T = np.eye(4)
        T[:3, :3] = R_cw.T
        T[:3, 3] = -R_cw.T @ tvec.reshape(3)
        return Relocalisation(T, uv[inl].astype(np.float32), X[inl], p[inl], len(q))


def _best_unique(q: I64, pid: I64, dist: I64, ratio: float) -> tuple[I64, I64]:
    """One-to-one matches from candidate pairs (query ``q``, point ``pid``, Hamming ``dist``), all (P,).

    A query keeps its nearest point when it is within ``_MAX_HAMMING`` and nearer than ``ratio`` times
    the nearest *other* point among its candidates; a point matched by several queries keeps the nearest.

    Returns:
        (queries (M,), their points (M,)), sorted by query.
    """
    if q.size == 0:
        return q, pid
    # Per (query, point) the smallest distance (a point may have descriptors from several keyframes).
    order = np.lexsort((dist, pid, q))
    q, pid, dist = q[order], pid[order], dist[order]
    first = np.ones(q.size, bool)
    first[1:] = (q[1:] != q[:-1]) | (pid[1:] != pid[:-1])
    q, pid, dist = q[first], pid[first], dist[first]
    # Per query: best and second-best point.
    order = np.lexsort((dist, q))
    q, pid, dist = q[order], pid[order], dist[order]
    start = np.ones(q.size, bool)
    start[1:] = q[1:] != q[:-1]
    idx = np.flatnonzero(start)
    has_second = np.append(idx[1:], q.size) - idx > 1
    second = np.where(has_second, dist[np.minimum(idx + 1, q.size - 1)], np.iinfo(np.int64).max)
    best_d = dist[idx]
    ok = (best_d <= _MAX_HAMMING) & (best_d < ratio * second)
    bq, bp, bd = q[idx][ok], pid[idx][ok], best_d[ok]
    # One query per point: the nearest.
    order = np.lexsort((bd, bp))
    bq, bp = bq[order], bp[order]
    first = np.ones(bq.size, bool)
    first[1:] = bp[1:] != bp[:-1]
    bq, bp = bq[first], bp[first]
    order = np.argsort(bq, kind="stable")
    return bq[order], bp[order]


def checked_relocalisation(
    found: Relocalisation, K: Intrinsics, cfg: AnchoredConfig, n_tracked: int, n_candidates: int
) -> _Tracked | _Failure:
    """A relocalised pose as a tracked result: LM on the matches within the tracking tolerance, then the
    tracking's own gates (``reloc_min_inliers`` of them, reprojection RMSE; the odometer adds the jump test).

    ``n_tracked`` is the frame's first-pass track count (reported on failure); the ``n_candidates``
    corners waiting for depth are not followed across a loss.
    """
    T = found.T_world_cam
    inl = residual_px(T, found.X_world, found.uv, K) < tolerance_px(T, found.X_world, K, cfg)
    n = int(inl.sum())
    if n < cfg.reloc_min_inliers:
        return _Failure("too_few_inliers", n_tracked, n)
    uv, X, ids = found.uv[inl], found.X_world[inl], found.ids[inl]
    T = refine_pose(X, uv, T, K)
    err = residual_px(T, X, uv, K)
    tol = tolerance_px(T, X, K, cfg)
    rmse = float(np.sqrt(np.mean((err * (cfg.ransac_reproj_px / tol)) ** 2)))  # as the odometer's tries
    if rmse > cfg.max_rmse_px:
        return _Failure("reprojection", n_tracked, n, rmse)
    c = n_candidates
    return _Tracked(T, uv, X, ids, n, rmse, 0, n, n, np.zeros((c, 2), np.float32), np.zeros(c, bool))
