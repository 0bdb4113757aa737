"""The ``anchored`` odometer: KLT tracks of points anchored to D0, pose by PnP, one frame at a time.

Per frame:

1. grey conversion (once);
2. pyramidal Lucas-Kanade of the tracked points from the last well-tracked frame, then
   backward, keeping points whose forward-backward error is below ``fb_max_px``
   (:func:`~byogg.odometry.anchored.tracking.track_klt`);
3. pose by PnP-RANSAC (last good pose as the initial guess) on the points' 3D world positions,
   then LM on the inliers (:mod:`~byogg.odometry.anchored.pose`);
4. guided re-tracking: the points that KLT lost or that disagree with that pose are tracked
   again from where the pose puts them (few pyramid levels), then LM again on all inliers;
5. acceptance: enough inliers, a clear share of the followed tracks agreeing with the pose, inlier
   reprojection RMSE small, no implausible jump; else the frame is reported with
   ``tracking_ok=False`` and the last good pose, and the next frame is tracked again from the
   last good frame (this is how the odometer recovers after a blank, noisy or blurred frame);
6. keyframes: new corners anchored on D0 when the tracks thin out
   (:mod:`~byogg.odometry.anchored.keyframes`).

There is no motion prediction by default: at 30 fps the frame-to-frame motion at the end of an
approach is dominated by tremor, and a constant-velocity prediction is further from the truth
than the last position (``predict_motion`` remains available). Guided re-tracking recovers
points whose KLT slipped by a period of a repetitive texture or could not follow a soft one at
the coarse pyramid levels; it runs only after a pose has been found, and is checked against it.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass

import cv2
import numpy as np
from numpy.typing import NDArray

from byogg.errors import InputError, ShapeError
from byogg.geometry.camera import Intrinsics
from byogg.odometry.anchored.config import AnchoredConfig
from byogg.odometry.anchored.keyframes import needs_keyframe, new_anchored_features
from byogg.odometry.anchored.pose import in_view, project, ransac_pose, refine_pose, residual_px, tolerance_px
from byogg.odometry.anchored.surface import D0Surface
from byogg.odometry.anchored.tracking import detect_corners, mask_border, track_klt
from byogg.types import DepthMap, OdometryResult, RgbFrame

__all__ = ["AnchoredOdometry", "AnchoredStats"]

log = logging.getLogger(__name__)

F64 = NDArray[np.float64]


@dataclass(frozen=True, slots=True, kw_only=True)
class AnchoredStats:
    """Diagnostics of the last processed frame.

    Attributes:
        index: frame index.
        tracking_ok: whether the pose was accepted.
        reason: ``"ok"``, ``"start"``, ``"too_few_tracks"``, ``"pnp_failed"``, ``"too_few_inliers"``,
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


@dataclass(frozen=True, slots=True)
class _Matches:
    """Tracks of one frame against a pose: positions, masks and the counts of the first pass."""

    p1: NDArray[np.float32]  # (N, 2) positions in the current frame
    good: NDArray[np.bool_]  # (N,) followed by KLT (either pass)
    inlier: NDArray[np.bool_]  # (N,) followed and within tolerance of the pose
    n_support: int
    n_retracked: int
    n_followed: int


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
        self._from_f0 = np.zeros(0, bool)
        self._T_world_cam = np.eye(4)
        self._T_world_cam_before: F64 | None = None  # pose of the good frame before the last good one
        self._frames_since_good = 0
        self._n_after_keyframe = 0
        self._n_keyframes = 0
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
        self._from_f0 = np.ones(len(X), bool)
        self._n_after_keyframe = len(X)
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
        )
        return OdometryResult(
            T_world_cam=np.eye(4),
            tracking_ok=True,
            timestamp_s=frame0.timestamp_s,
            index=frame0.index,
            n_tracked=n,
        )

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
        K = self._checked_intrinsics(frame)
        cfg = self.config
        gray = cv2.cvtColor(frame.image_rgb_u8, cv2.COLOR_RGB2GRAY)
        self._frames_since_good += 1
        if len(self._pts_prev) < cfg.min_inliers:
            return self._fail(frame, "too_few_tracks", 0)

        # 1. KLT forward (from the last good position or a constant-velocity prediction) and backward.
        T_guess, init = self._motion_guess(K)
        assert self._gray_prev is not None
        p1, good = track_klt(self._gray_prev, gray, self._pts_prev, init, cfg.pyramid_levels, K, cfg)
        n_tracked = int(good.sum())
        if n_tracked < cfg.min_inliers:
            return self._fail(frame, "too_few_tracks", n_tracked)

        # 2. Pose: PnP-RANSAC from the guess, LM on the inliers.
        sel = np.flatnonzero(good)
        T_new, reason = ransac_pose(self._X_world[sel], p1[sel], T_guess, K, cfg)
        if T_new is None:
            return self._fail(frame, reason, n_tracked)

        # 3.-4. Guided re-tracking, then LM again on all inliers.
        m = self._match(gray, T_new, p1, good)
        counts = {"n_support": m.n_support, "n_followed": m.n_followed}
        n_inl = int(m.inlier.sum())
        if n_inl < cfg.min_inliers:
            return self._fail(frame, "too_few_inliers", n_tracked, n_inl, **counts)
        T_new = refine_pose(self._X_world[m.inlier], m.p1[m.inlier], T_new, K)
        err = residual_px(T_new, self._X_world, m.p1, K)
        tol = tolerance_px(T_new, self._X_world, K, cfg)
        inlier = m.good & (err < tol)
        n_inl = int(inlier.sum())
        if n_inl < cfg.min_inliers:
            return self._fail(frame, "too_few_inliers", n_tracked, n_inl, **counts)
        if n_inl < cfg.min_inlier_fraction * m.n_followed:
            # The pose explains only a small share of the points it puts in view, even after guided
            # re-tracking: a wrong consensus (a repetitive texture's wrong period, a mismatched cluster).
            return self._fail(frame, "weak_consensus", n_tracked, n_inl, **counts)
        # RMSE in units of the base tolerance (each residual scaled by ransac_reproj_px / its tolerance).
        rmse = float(np.sqrt(np.mean((err[inlier] * (cfg.ransac_reproj_px / tol[inlier])) ** 2)))
        if rmse > cfg.max_rmse_px:
            return self._fail(frame, "reprojection", n_tracked, n_inl, rmse, **counts)
        step = float(np.linalg.norm(T_new[:3, 3] - self._T_world_cam[:3, 3]))
        if step > cfg.max_step_m * self._frames_since_good:
            return self._fail(frame, "jump", n_tracked, n_inl, rmse, **counts)

        # 5. Accept: keep the inliers as the tracks of the next frame; 6. top up at a keyframe.
        self._accept(gray, T_new, m.p1, inlier)
        n_now = len(self._pts_prev)
        n_added = self._keyframe(gray) if needs_keyframe(n_now, self._n_after_keyframe, cfg) else 0
        self.last_stats = AnchoredStats(
            index=frame.index,
            tracking_ok=True,
            reason="ok",
            n_tracked=n_tracked,
            n_inliers=n_inl,
            reproj_rmse_px=rmse,
            n_from_f0=int(self._from_f0[:n_now].sum()),
            n_added=n_added,
            n_keyframes=self._n_keyframes,
            n_retracked=m.n_retracked,
            **counts,
        )
        return OdometryResult(
            T_world_cam=T_new.copy(),
            tracking_ok=True,
            timestamp_s=frame.timestamp_s,
            index=frame.index,
            n_tracked=n_inl,
        )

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

    def _motion_guess(self, K: Intrinsics) -> tuple[F64, F64 | None]:
        """The pose to start from and the tracks' predicted pixels (N, 2) (None: their last position).

        With ``predict_motion``, the constant-velocity prediction from the last two good frames when
        they are consecutive; otherwise the last good pose.
        """
        if (
            self.config.predict_motion
            and self._frames_since_good == 1
            and self._T_world_cam_before is not None
        ):
            T_guess = self._T_world_cam @ (np.linalg.inv(self._T_world_cam_before) @ self._T_world_cam)
            return T_guess, project(T_guess, self._X_world, K)
        return self._T_world_cam, None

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

    def _accept(
        self, gray: NDArray[np.uint8], T_new: F64, p1: NDArray[np.float32], inlier: NDArray[np.bool_]
    ) -> None:
        """Make ``T_new`` the last good pose and the inliers the tracks of the next frame."""
        # The velocity is known only between two consecutive good frames.
        self._T_world_cam_before = self._T_world_cam if self._frames_since_good == 1 else None
        self._T_world_cam = T_new
        self._frames_since_good = 0
        self._gray_prev = gray
        self._pts_prev = np.ascontiguousarray(p1[inlier], dtype=np.float32)
        self._X_world = self._X_world[inlier]
        self._from_f0 = self._from_f0[inlier]

    def _keyframe(self, gray: NDArray[np.uint8]) -> int:
        """Top up the tracks with new corners anchored to D0; returns how many were added."""
        assert self._surface is not None
        pts, X, n_detected = new_anchored_features(
            gray, self._pts_prev, self._X_world, self._T_world_cam, self._surface
        )
        if len(pts):
            self._pts_prev = np.concatenate([self._pts_prev, pts]).astype(np.float32)
            self._X_world = np.concatenate([self._X_world, X])
            self._from_f0 = np.concatenate([self._from_f0, np.zeros(len(pts), bool)])
            log.debug("anchored: keyframe, %d/%d new corners anchored", len(pts), n_detected)
        self._n_after_keyframe = len(self._pts_prev)
        self._n_keyframes += 1
        return len(pts)

    def _fail(
        self,
        frame: RgbFrame,
        reason: str,
        n_tracked: int,
        n_inl: int = 0,
        rmse: float = math.nan,
        n_support: int = 0,
        n_followed: int = 0,
    ) -> OdometryResult:
        log.debug("anchored: frame %d not tracked (%s)", frame.index, reason)
        self.last_stats = AnchoredStats(
            index=frame.index,
            tracking_ok=False,
            reason=reason,
            n_tracked=n_tracked,
            n_inliers=n_inl,
            reproj_rmse_px=rmse,
            n_from_f0=0,
            n_added=0,
            n_keyframes=self._n_keyframes,
            n_support=n_support,
            n_followed=n_followed,
        )
        return OdometryResult(
            T_world_cam=self._T_world_cam.copy(),
            tracking_ok=False,
            timestamp_s=frame.timestamp_s,
            index=frame.index,
            n_tracked=0,
        )
