"""The ``anchored`` odometer: KLT tracks of points anchored to D0, pose by PnP, one frame at a time.

Per frame:

1. grey conversion (once);
2. pyramidal Lucas-Kanade of the tracked points (and of the candidates, corners waiting for a 3D
   point, :mod:`~byogg.odometry.anchored.candidates`) from the last well-tracked frame, then
   backward, keeping points whose forward-backward error is below ``fb_max_px``
   (:func:`~byogg.odometry.anchored.tracking.track_klt`);
3. pose by PnP-RANSAC (last good pose as the initial guess) on the points' 3D world positions,
   then LM on the inliers (:mod:`~byogg.odometry.anchored.pose`);
4. guided re-tracking: the points that KLT lost or that disagree with that pose are tracked
   again from where the pose puts them (few pyramid levels), then LM again on all inliers;
5. acceptance: enough inliers, a clear share of the followed tracks agreeing with the pose, inlier
   reprojection RMSE small, no implausible jump;
6. if that fails, the same from the constant-velocity prediction at the frame's capture time
   (:mod:`~byogg.odometry.anchored.motion`: a dropped frame or a fast turn; with fewer points than
   PnP-RANSAC needs, the pose from them and the prediction as a prior), with ``frame_depth`` ICP of
   the frame's depth on the last good frame's (:mod:`~byogg.odometry.anchored.icp`), then re-acquisition
   against the keyframe map (:mod:`~byogg.odometry.anchored.relocalise`); if all fail, the frame
   is reported with ``tracking_ok=False`` and the last good pose, and the next frame is tried again
   the same way (from the last good frame, the prediction, the map);
7. upkeep: candidates with enough parallax are triangulated into points; a map keyframe is stored
   when the viewpoint is new; when the tracks thin out, the points of the map keyframe nearest in
   viewpoint are tracked again from its image, then new corners are anchored: on
   D0 by ray casting (:mod:`~byogg.odometry.anchored.keyframes`), on the frame's own depth with
   ``frame_depth``, or kept as candidates. With ``frame_depth`` the tracked points' measured depths
   also enter the final pose solve (:func:`~byogg.odometry.anchored.pose.refine_rgbd`). Within a time
   budget (:meth:`AnchoredOdometry.update_by`) the upkeep that does not fit waits for a later frame.

There is no motion prediction on the first try by default: at 30 fps the frame-to-frame motion at
the end of an approach is dominated by tremor, and a constant-velocity prediction is further from
the truth than the last position (``predict_motion`` puts it first). Guided re-tracking recovers
points whose KLT slipped by a period of a repetitive texture or could not follow a soft one at
the coarse pyramid levels; it runs only after a pose has been found, and is checked against it.
"""

from __future__ import annotations

import logging

import cv2
import numpy as np
from numpy.typing import NDArray

from byogg.errors import InputError, ShapeError
from byogg.geometry.camera import Intrinsics
from byogg.geometry.se3 import se3_log
from byogg.odometry.anchored.budget import StepBudget
from byogg.odometry.anchored.candidates import Candidates
from byogg.odometry.anchored.config import AnchoredConfig
from byogg.odometry.anchored.icp import depth_motion
from byogg.odometry.anchored.keyframes import anchor_new, anchor_on_depth, needs_keyframe, new_corners
from byogg.odometry.anchored.motion import ConstantVelocity
from byogg.odometry.anchored.pose import (
    in_view,
    project,
    ransac_pose,
    refine_pose,
    refine_rgbd,
    refine_with_prior,
    residual_px,
    tolerance_px,
)
from byogg.odometry.anchored.relocalise import KeyframeMap, checked_relocalisation
from byogg.odometry.anchored.results import AnchoredStats, _Failure, _Matches, _Tracked
from byogg.odometry.anchored.surface import D0Surface
from byogg.odometry.anchored.tracking import detect_corners, mask_border, track_klt
from byogg.types import DepthMap, OdometryResult, RgbFrame

__all__ = ["AnchoredOdometry", "AnchoredStats"]

log = logging.getLogger(__name__)

F64 = NDArray[np.float64]


class AnchoredOdometry:
    """KLT + PnP odometry on 3D points anchored to D0 (see :mod:`byogg.odometry.anchored`).

    Satisfies :class:`byogg.odometry.base.Odometry`. Create it with
    ``ODOMETRY.create("anchored", ...)`` or directly from an :class:`AnchoredConfig`.
    """

    def __init__(self, config: AnchoredConfig | None = None) -> None:
        self.config = config or AnchoredConfig()
        self.reset()

    # -- public API --------------------------------------------------------------------------

    def reset(self) -> None:
        """Forget everything (the next call must be :meth:`start`)."""
        self._started = False
        self._intrinsics: Intrinsics | None = None
        self._surface: D0Surface | None = None
        self._gray_prev: NDArray[np.uint8] | None = None
        self._pts_prev = np.zeros((0, 2), np.float32)
        self._X_world = np.zeros((0, 3))
        self._ids = np.zeros(0, np.int64)  # point ids: 0 .. n_f0 - 1 anchored at F0, then one per new point
        self._n_f0 = 0
        self._next_id = 0
        self._T_world_cam = np.eye(4)
        self._motion = ConstantVelocity(self.config.motion_max_gap_s)
        self._cand = Candidates.empty()
        self._map = KeyframeMap(self.config)
        self._frames_since_good = 0
        self._n_after_keyframe = 0
        self._n_keyframes = 0
        self._keyframe_index = 0  # update count at the last keyframe (0: F0)
        self._depth_cur: NDArray[np.float32] | None = None  # this frame's own depth (frame_depth)
        self._depth_prev: NDArray[np.float32] | None = None  # the last good frame's (frame_depth)
        self._klt_last: tuple[NDArray[np.float32], NDArray[np.bool_]] | None = None  # this frame's first KLT
        self._T_pred: F64 | None = None  # this frame's constant-velocity prediction
        self._frame_index = 0  # updates since start: frames given, not the camera's numbers (which skip drops)
        self._budget = StepBudget()
        self.last_stats: AnchoredStats | None = None

    def start(self, frame0: RgbFrame, depth0: DepthMap) -> OdometryResult:
        """Begin at F0: detect corners with usable metric depth, anchor them; returns the identity.

        Args:
            frame0: the reference frame F0.
            depth0: its metric depth D0 (same size and intrinsics).

        Returns:
            The identity pose, ``tracking_ok=True``, ``n_tracked`` = anchored points.

        Raises:
            ShapeError: if D0 and F0 differ in size.
        """
        self.reset()
        cfg = self.config
        K = frame0.intrinsics
        if depth0.depth_m.shape != (K.height_px, K.width_px):
            raise ShapeError(
                f"anchored.start: depth0 must have the size of frame0 {(K.height_px, K.width_px)}, got {depth0.depth_m.shape}",
                expected=(K.height_px, K.width_px),
                actual=depth0.depth_m.shape,
            )
        self._intrinsics = K
        surface = D0Surface.from_depth(depth0, cfg)
        self._surface = surface
        gray = cv2.cvtColor(frame0.image_rgb_u8, cv2.COLOR_RGB2GRAY)
        mask = np.zeros(gray.shape, np.uint8)
        mask[surface.usable] = 255
        mask_border(mask, cfg.border_px)
        pts = detect_corners(gray, mask, cfg.max_features, cfg)
        if len(pts):
            z = surface.sample(pts[:, 0].astype(np.float64), pts[:, 1].astype(np.float64))
            keep = np.isfinite(z)
            pts, z = pts[keep], z[keep]
            X = K.unproject(pts.astype(np.float64), z)
        else:
            X = np.zeros((0, 3))
        self._gray_prev = gray
        self._pts_prev = np.ascontiguousarray(pts, dtype=np.float32)
        self._X_world = X
        self._ids = np.arange(len(X), dtype=np.int64)
        self._n_f0 = self._next_id = len(X)
        self._n_after_keyframe = len(X)
        self._motion.reset(np.eye(4), frame0.timestamp_s)
        self._keyframe_index = self._frame_index = 0
        if cfg.relocalise:
            self._map.add(frame0.index, gray, self._pts_prev, X, self._ids, np.eye(4))
        self._started = True
        log.debug("anchored: F0 with %d anchored corners", len(X))
        n = len(X)
        self.last_stats = AnchoredStats(
            index=frame0.index,
            tracking_ok=True,
            reason="start",
            n_tracked=n,
            n_inliers=n,
            reproj_rmse_px=0.0,
            n_from_f0=n,
            n_added=n,
            n_keyframes=0,
            n_map_keyframes=len(self._map.keyframes),
        )
        return OdometryResult(
            T_world_cam=np.eye(4),
            tracking_ok=True,
            timestamp_s=frame0.timestamp_s,
            index=frame0.index,
            n_tracked=n,
        )

    @property
    def deferred_counts(self) -> dict[str, int]:
        """Upkeep steps deferred by :meth:`update_by` since :meth:`start`, by name (``budget.DEFERRABLE``)."""
        return dict(self._budget.counts)

    def update_by(self, frame: RgbFrame, deadline_s: float) -> OdometryResult:
        """:meth:`update` within a time budget (:class:`byogg.pipeline.DeadlineOdometry`).

        The pose is solved as always; a keyframe's new corners, a map keyframe or a relocalisation attempt
        whose recent cost exceeds the time left before ``deadline_s`` (``time.perf_counter`` seconds) waits
        for a later frame (:mod:`~byogg.odometry.anchored.budget`); ``last_stats.deferred`` names them.
        """
        self._budget.begin(deadline_s)
        return self._update(frame)

    def update(self, frame: RgbFrame) -> OdometryResult:
        """Track the next frame.

        Args:
            frame: the next RGB frame, same size and intrinsics as F0.

        Returns:
            Its metric pose ``T_world_cam`` (world = F0); with ``tracking_ok=False`` the pose
            is the last good one.

        Raises:
            InputError: if :meth:`start` was not called.
            ShapeError: if the frame size differs from F0's.
        """
        self._budget.begin(None)
        return self._update(frame)

    def _update(self, frame: RgbFrame) -> OdometryResult:
        K = self._checked_intrinsics(frame)
        cfg = self.config
        gray = cv2.cvtColor(frame.image_rgb_u8, cv2.COLOR_RGB2GRAY)
        self._frames_since_good += 1
        self._frame_index += 1
        self._depth_cur = self._frame_depth(frame)
        self._klt_last = None
        self._T_pred = self._motion.predict(frame.timestamp_s)  # None: no velocity
        failure = _Failure("too_few_tracks", 0)
        for n_try, (T_guess, init, T_prior) in enumerate(self._guesses(K)):
            out = self._track(gray, T_guess, init, K, T_prior)
            if isinstance(out, _Tracked):
                return self._accept(frame, gray, out, out.reason if out.reason != "ok" else ("ok" if n_try == 0 else "ok_motion"))
            if n_try == 0:
                failure = out
        if self._depth_cur is not None and self._depth_prev is not None and cfg.icp_step_px > 0:
            out = self._track_icp(K)
            if isinstance(out, _Tracked):
                return self._accept(frame, gray, out, "ok_depth")
        # Each lost frame of a short loss tries the map; a long one (a plain surface filling the view) every 3rd.
        reloc = cfg.relocalise and (self._frames_since_good <= 5 or self._frames_since_good % 3 == 0)
        if reloc and self._budget.allows("relocalise"):
            with self._budget.timed("relocalise"):
                found = self._map.relocalise(gray, K)
            if found is not None:
                out = checked_relocalisation(found, K, cfg, failure.n_tracked, len(self._cand))
                if isinstance(out, _Tracked) and not self._jumped(out.T):
                    return self._accept(frame, gray, out, "relocalised")
        return self._fail(frame, failure)

    # -- internals ---------------------------------------------------------------------------

    def _checked_intrinsics(self, frame: RgbFrame) -> Intrinsics:
        """F0's camera, once :meth:`start` was called and ``frame`` has its size."""
        if not self._started or self._intrinsics is None or self._gray_prev is None:
            raise InputError("anchored.update: call start(frame0, depth0) first")
        K = self._intrinsics
        if frame.intrinsics.size_wh != K.size_wh:
            raise ShapeError(
                f"anchored.update: frame size {frame.intrinsics.size_wh} differs from F0's {K.size_wh}",
                expected=K.size_wh,
                actual=frame.intrinsics.size_wh,
            )
        return K

    def _guesses(self, K: Intrinsics) -> list[tuple[F64, F64 | None, F64 | None]]:
        """The tries of this frame: (pose to start from, the tracks' predicted pixels (N, 2) or None,
        the motion prior for few points or None).

        The last good pose with the tracks where they were, and the constant-velocity prediction at the
        frame's time with the tracks where it puts them (and it as the prior of the few-points solve);
        ``predict_motion`` puts the prediction first, ``retry_with_motion`` adds the other as a second try.
        """
        cfg = self.config
        if len(self._pts_prev) < cfg.min_inliers:
            return []
        still: tuple[F64, F64 | None, F64 | None] = (self._T_world_cam, None, None)
        T_pred = self._T_pred if (cfg.predict_motion or cfg.retry_with_motion) else None
        if T_pred is None:
            return [still]
        moving = (T_pred, project(T_pred, self._X_world, K), T_pred)
        tries = [moving, still] if cfg.predict_motion else [still, moving]
        return tries if cfg.retry_with_motion else tries[:1]

    def _track(
        self, gray: NDArray[np.uint8], T_guess: F64, init: F64 | None, K: Intrinsics, T_prior: F64 | None = None
    ) -> _Tracked | _Failure:
        """One try: KLT from the last good frame, PnP-RANSAC, guided re-tracking, LM and the gates; with a
        motion prior ``T_prior``, too few points for these go to :meth:`_track_few`."""
        cfg = self.config
        assert self._gray_prev is not None
        n = len(self._pts_prev)
        p0 = np.concatenate([self._pts_prev, self._cand.uv]) if len(self._cand) else self._pts_prev
        if init is not None and len(self._cand):
            init = np.concatenate([init, np.full((len(self._cand), 2), np.nan)])
        p1, good = track_klt(self._gray_prev, gray, p0, init, cfg.pyramid_levels, K, cfg)
        cand_uv, cand_ok = p1[n:], good[n:]
        p1, good = p1[:n], good[:n]
        if self._klt_last is None:
            self._klt_last = (p1.copy(), good.copy())
        n_tracked = int(good.sum())
        few = T_prior is not None and cfg.prior_min_inliers > 0
        if n_tracked < cfg.min_inliers:
            if few:
                return self._track_few(p1, good, T_prior, K, n_tracked, cand_uv, cand_ok)
            return _Failure("too_few_tracks", n_tracked)
        sel = np.flatnonzero(good)
        T_new, reason = ransac_pose(self._X_world[sel], p1[sel], T_guess, K, cfg)
        if T_new is None:
            if few:
                return self._track_few(p1, good, T_prior, K, n_tracked, cand_uv, cand_ok)
            return _Failure(reason, n_tracked)
        m = self._match(gray, T_new, p1, good)
        counts = {"n_support": m.n_support, "n_followed": m.n_followed}
        n_inl = int(m.inlier.sum())
        if n_inl < cfg.min_inliers:
            if few:
                return self._track_few(m.p1, m.good, T_prior, K, n_tracked, cand_uv, cand_ok)
            return _Failure("too_few_inliers", n_tracked, n_inl, **counts)
        T_new = refine_pose(self._X_world[m.inlier], m.p1[m.inlier], T_new, K)
        if self._depth_cur is not None:  # frame_depth: the tracked points' measured depths join the solve
            T_new = self._refine_with_depth(T_new, m.p1, m.inlier, K)
        err = residual_px(T_new, self._X_world, m.p1, K)
        tol = tolerance_px(T_new, self._X_world, K, cfg)
        inlier = m.good & (err < tol)
        n_inl = int(inlier.sum())
        if n_inl < cfg.min_inliers:
            return _Failure("too_few_inliers", n_tracked, n_inl, **counts)
        if n_inl < cfg.min_inlier_fraction * m.n_followed:
            # The pose explains only a small share of the points it puts in view, even after guided
            # re-tracking: a wrong consensus (a repetitive texture's wrong period, a mismatched cluster).
            return _Failure("weak_consensus", n_tracked, n_inl, **counts)
        # RMSE in units of the base tolerance (each residual scaled by ransac_reproj_px / its tolerance).
        rmse = float(np.sqrt(np.mean((err[inlier] * (cfg.ransac_reproj_px / tol[inlier])) ** 2)))
        if rmse > cfg.max_rmse_px:
            return _Failure("reprojection", n_tracked, n_inl, rmse, **counts)
        if self._jumped(T_new):
            return _Failure("jump", n_tracked, n_inl, rmse, **counts)
        return _Tracked(
            T_new, m.p1[inlier], self._X_world[inlier], self._ids[inlier], n_tracked, rmse, m.n_retracked,
            **counts, cand_uv=cand_uv, cand_ok=cand_ok,
        )

    def _track_few(
        self,
        p1: NDArray[np.float32],
        good: NDArray[np.bool_],
        T_prior: F64,
        K: Intrinsics,
        n_tracked: int,
        cand_uv: NDArray[np.float32],
        cand_ok: NDArray[np.bool_],
    ) -> _Tracked | _Failure:
        """Too few points for PnP-RANSAC: the pose from them and the constant-velocity prior together.

        The prior's standard deviations are ``prior_sigma_fraction`` of the predicted step (at least
        ``prior_sigma_min_m`` and ``prior_sigma_min_deg``); the pose needs ``prior_min_inliers``
        points within their tolerance, the same share of the followed tracks as any pose, the
        reprojection RMSE and no jump. Reported as ``reason="ok_prior"``.
        """
        cfg = self.config
        sel = np.flatnonzero(good)
        if sel.size < cfg.prior_min_inliers:
            return _Failure("too_few_tracks", n_tracked)
        step = se3_log(np.linalg.inv(self._T_world_cam) @ T_prior)
        sig_t = max(cfg.prior_sigma_min_m, cfg.prior_sigma_fraction * float(np.linalg.norm(step[:3])))
        sig_r = max(np.deg2rad(cfg.prior_sigma_min_deg), cfg.prior_sigma_fraction * float(np.linalg.norm(step[3:])))
        X = self._X_world
        T = refine_with_prior(X[sel], p1[sel].astype(np.float64), T_prior, sig_t, sig_r, K)
        tol = tolerance_px(T, X, K, cfg)
        inlier = good & (residual_px(T, X, p1, K) < tol)
        if int(inlier.sum()) < cfg.prior_min_inliers:
            return _Failure("too_few_inliers", n_tracked, int(inlier.sum()))
        T = refine_with_prior(X[inlier], p1[inlier].astype(np.float64), T_prior, sig_t, sig_r, K)
        err = residual_px(T, X, p1, K)
        tol = tolerance_px(T, X, K, cfg)
        inlier = good & (err < tol)
        n_inl = int(inlier.sum())
        n_followed = int((good & in_view(project(T, X, K), K, cfg.border_px)).sum())
        if n_inl < cfg.prior_min_inliers:
            return _Failure("too_few_inliers", n_tracked, n_inl, n_followed=n_followed)
        if n_inl < cfg.min_inlier_fraction * n_followed:
            return _Failure("weak_consensus", n_tracked, n_inl, n_followed=n_followed)
        rmse = float(np.sqrt(np.mean((err[inlier] * (cfg.ransac_reproj_px / tol[inlier])) ** 2)))
        if rmse > cfg.max_rmse_px:
            return _Failure("reprojection", n_tracked, n_inl, rmse, n_followed=n_followed)
        if self._jumped(T):
            return _Failure("jump", n_tracked, n_inl, rmse, n_followed=n_followed)
        return _Tracked(
            T, p1[inlier], X[inlier], self._ids[inlier], n_tracked, rmse, 0, n_inl, n_followed,
            cand_uv, cand_ok, reason="ok_prior",
        )

    def _refine_with_depth(self, T: F64, p1: NDArray[np.float32], inlier: NDArray[np.bool_], K: Intrinsics) -> F64:
        """Gauss-Newton on the inliers' reprojection and depth errors (the frame's depth where smooth)."""
        cfg = self.config
        assert self._depth_cur is not None
        sel = np.flatnonzero(inlier)
        ok, Xc = anchor_on_depth(p1[sel], self._depth_cur, np.eye(4), K, cfg)
        z = np.where(ok, Xc[:, 2], np.nan)
        sigma_z = cfg.depth_sigma_m + cfg.depth_sigma_per_m2 * np.where(ok, z, 1.0) ** 2
        return refine_rgbd(self._X_world[sel], p1[sel].astype(np.float64), z, T, K, cfg.ransac_reproj_px / 2, sigma_z)

    def _track_icp(self, K: Intrinsics) -> _Tracked | _Failure:
        """``frame_depth``, too few image points: the pose by ICP of this frame's depth on the last good frame's.

        The gates of :func:`~byogg.odometry.anchored.icp.depth_motion` and no jump; the KLT tracks that agree
        with the pose carry on (the keyframe that follows anchors new corners on this frame's depth).
        """
        cfg = self.config
        assert self._depth_cur is not None and self._depth_prev is not None
        T_guess = self._T_world_cam if self._T_pred is None else self._T_pred
        found = depth_motion(self._depth_cur, self._depth_prev, np.linalg.inv(self._T_world_cam) @ T_guess, K, cfg)
        if isinstance(found, str):
            return _Failure("icp", 0)
        T_prev_cur, n_pairs, rmse = found
        T = self._T_world_cam @ T_prev_cur
        if self._jumped(T):
            return _Failure("jump", 0, n_pairs, rmse)
        n = len(self._pts_prev)
        if self._klt_last is not None and len(self._klt_last[0]) == n and n:
            p1, good = self._klt_last
            inl = good & (residual_px(T, self._X_world, p1, K) < tolerance_px(T, self._X_world, K, cfg))
        else:
            p1, inl = self._pts_prev, np.zeros(n, bool)
        c = len(self._cand)
        return _Tracked(
            T, p1[inl], self._X_world[inl], self._ids[inl], int(inl.sum()), rmse, 0, int(inl.sum()), n,
            np.zeros((c, 2), np.float32), np.zeros(c, bool), reason="ok_depth",
        )

    def _jumped(self, T_new: F64) -> bool:
        """Whether ``T_new`` is further from the last good pose than ``max_step_m`` per frame since."""
        step = float(np.linalg.norm(T_new[:3, 3] - self._T_world_cam[:3, 3]))
        return step > self.config.max_step_m * self._frames_since_good

    def _match(
        self, gray: NDArray[np.uint8], T_new: F64, p1: NDArray[np.float32], good: NDArray[np.bool_]
    ) -> _Matches:
        """The tracks that agree with ``T_new``, after guided re-tracking of the others.

        The points KLT lost or that disagree with the pose are tracked again, starting where the pose
        puts them (a one-period slip on a repetitive texture, a soft texture the coarse pyramid levels
        could not follow). ``p1`` and ``good`` are updated in place.
        """
        cfg = self.config
        K = self._intrinsics
        assert K is not None and self._gray_prev is not None
        err = residual_px(T_new, self._X_world, p1, K)
        tol = tolerance_px(T_new, self._X_world, K, cfg)
        inlier = good & (err < tol)
        n_support = int(inlier.sum())
        pred = project(T_new, self._X_world, K)
        visible = in_view(pred, K, cfg.border_px)
        n_retracked = 0
        if cfg.guided_retrack:
            redo = np.flatnonzero(~inlier & visible)
            if redo.size:
                p1r, goodr = track_klt(
                    self._gray_prev, gray, self._pts_prev[redo], pred[redo], cfg.guided_pyramid_levels, K, cfg
                )
                p1[redo[goodr]] = p1r[goodr]
                good[redo[goodr]] = True
                err = residual_px(T_new, self._X_world, p1, K)
                inlier = good & (err < tol)
                n_retracked = int(inlier[redo].sum())
        n_followed = int((good & visible).sum())
        return _Matches(p1, good, inlier, n_support, n_retracked, n_followed)

    def _accept(self, frame: RgbFrame, gray: NDArray[np.uint8], tr: _Tracked, reason: str) -> OdometryResult:
        """Make ``tr`` the last good pose, its inliers the next frame's tracks; map and keyframe upkeep."""
        cfg = self.config
        if reason == "relocalised":
            self._motion.reset(tr.T, frame.timestamp_s)  # the velocity before the loss is stale
        else:
            self._motion.accept(tr.T, frame.timestamp_s)
        self._T_world_cam = tr.T
        self._frames_since_good = 0
        self._gray_prev = gray
        self._depth_prev = self._depth_cur
        self._pts_prev = np.ascontiguousarray(tr.pts, dtype=np.float32)
        self._X_world = tr.X
        self._ids = tr.ids
        n_promoted = self._promote(tr)
        n_now = len(self._pts_prev)
        if cfg.relocalise and self._map.wants(tr.T) and self._budget.allows("map_keyframe"):
            with self._budget.timed("map_keyframe"):
                self._map.add(frame.index, gray, self._pts_prev, self._X_world, self._ids, tr.T)
        n_added = 0
        if needs_keyframe(n_now, self._n_after_keyframe, cfg, self._frame_index - self._keyframe_index):
            if self._budget.allows("keyframe", urgent=n_now < 2 * cfg.min_inliers):
                with self._budget.timed("keyframe"):
                    n_added = self._keyframe(gray, self._depth_cur)
        self.last_stats = AnchoredStats(
            index=frame.index,
            tracking_ok=True,
            reason=reason,
            n_tracked=tr.n_tracked,
            n_inliers=n_now,
            reproj_rmse_px=tr.rmse,
            n_from_f0=int((self._ids[:n_now] < self._n_f0).sum()),
            n_added=n_added,
            n_keyframes=self._n_keyframes,
            n_retracked=tr.n_retracked,
            n_support=tr.n_support,
            n_followed=tr.n_followed,
            n_map_keyframes=len(self._map.keyframes),
            n_promoted=n_promoted,
            n_candidates=len(self._cand),
            deferred=tuple(self._budget.deferred),
        )
        return OdometryResult(
            T_world_cam=tr.T.copy(),
            tracking_ok=True,
            timestamp_s=frame.timestamp_s,
            index=frame.index,
            n_tracked=n_now,
        )

    def _promote(self, tr: _Tracked) -> int:
        """Advance the candidates to the accepted frame; the triangulated ones join the tracks."""
        K = self._intrinsics
        assert K is not None
        uv, X = self._cand.update(tr.cand_uv, tr.cand_ok, tr.T, K, self.config)
        if len(uv):
            self._pts_prev = np.concatenate([self._pts_prev, uv]).astype(np.float32)
            self._X_world = np.concatenate([self._X_world, X])
            self._ids = np.concatenate([self._ids, self._next_id + np.arange(len(uv), dtype=np.int64)])
            self._next_id += len(uv)
        return len(uv)

    def _frame_depth(self, frame: RgbFrame) -> NDArray[np.float32] | None:
        """The frame's own depth when ``frame_depth`` is on and the frame has one, else None."""
        if not self.config.frame_depth or frame.depth_sensor_m is None:
            return None
        return frame.depth_sensor_m

    def _keyframe(self, gray: NDArray[np.uint8], depth_m: NDArray[np.float32] | None = None) -> int:
        """Top up the tracks: map points seen again, then new corners anchored on D0 (or on the frame's own
        depth ``depth_m`` (H, W) when given; without depth they become candidates); returns how many."""
        cfg = self.config
        K = self._intrinsics
        assert self._surface is not None and K is not None
        n_seen = 0
        if cfg.relocalise and cfg.reobserve_levels >= 0:  # from the map keyframe nearest in viewpoint
            uv, pid = self._map.reobserve(gray, self._T_world_cam, K, self._ids, self._map.nearest(self._T_world_cam))
            if len(pid):
                self._pts_prev = np.concatenate([self._pts_prev, uv]).astype(np.float32)
                self._X_world = np.concatenate([self._X_world, self._map.points(pid)])
                self._ids = np.concatenate([self._ids, pid])
                n_seen = len(pid)
        taken = np.concatenate([self._pts_prev, self._cand.uv]) if len(self._cand) else self._pts_prev
        new = new_corners(gray, taken, cfg, cfg.max_features - len(self._pts_prev))
        n_anchored = 0
        if len(new):
            if depth_m is not None:
                ok, X = anchor_on_depth(new, depth_m, self._T_world_cam, K, cfg)
            else:
                ok, X = anchor_new(new, self._X_world, self._T_world_cam, self._surface)
                if cfg.max_candidates > 0:
                    self._cand.add(new[~ok], self._T_world_cam, K, cfg.max_candidates)
            n_anchored = int(ok.sum())
            self._pts_prev = np.concatenate([self._pts_prev, new[ok]]).astype(np.float32)
            self._X_world = np.concatenate([self._X_world, X[ok]])
            self._ids = np.concatenate([self._ids, self._next_id + np.arange(n_anchored, dtype=np.int64)])
            self._next_id += n_anchored
            log.debug(
                "anchored: keyframe, %d map points seen again, %d/%d new corners anchored",
                n_seen, n_anchored, len(new),
            )
        n_new = n_seen + n_anchored
        self._n_after_keyframe = len(self._pts_prev)
        self._n_keyframes += 1
        self._keyframe_index = self._frame_index
        return n_new

    def _fail(self, frame: RgbFrame, f: _Failure) -> OdometryResult:
        log.debug("anchored: frame %d not tracked (%s)", frame.index, f.reason)
        self.last_stats = AnchoredStats(
            index=frame.index,
            tracking_ok=False,
            reason=f.reason,
            n_tracked=f.n_tracked,
            n_inliers=f.n_inl,
            reproj_rmse_px=f.rmse,
            n_from_f0=0,
            n_added=0,
            n_keyframes=self._n_keyframes,
            n_support=f.n_support,
            n_followed=f.n_followed,
            n_map_keyframes=len(self._map.keyframes),
            deferred=tuple(self._budget.deferred),
        )
        return OdometryResult(
            T_world_cam=self._T_world_cam.copy(),
            tracking_ok=False,
            timestamp_s=frame.timestamp_s,
            index=frame.index,
            n_tracked=0,
        )
