"""Camera pose of the ``anchored`` odometer from 2D-3D correspondences: PnP-RANSAC, then LM.

Poses are ``T_world_cam`` (see :mod:`byogg.geometry.se3`), world = camera frame of F0; OpenCV's
``rvec, tvec`` describe ``T_cam_world``. The inlier tolerance is per point: ``ransac_reproj_px``
plus ``point_sigma_m`` (the metric uncertainty of an anchored point: D0's error, the pose error
inherited at its keyframe) seen at the point's depth, ``fx * point_sigma_m / z``. A fixed pixel
threshold rejects correct points at 2-5 cm, where 0.2 mm is several pixels, and RANSAC then
keeps a biased subset or fails.
"""

from __future__ import annotations

import cv2
import numpy as np
from numpy.typing import NDArray

from byogg.geometry.camera import Intrinsics
from byogg.geometry.se3 import inverse, se3_exp, se3_log
from byogg.odometry.anchored.config import AnchoredConfig

__all__ = [
    "in_view", "project", "ransac_pose", "refine_pose", "refine_rgbd", "refine_with_prior", "residual_px", "tolerance_px"
]

F64 = NDArray[np.float64]


def _rodrigues_from_T_cam_world(T_cam_world: F64) -> tuple[F64, F64]:
    rvec, _ = cv2.Rodrigues(np.ascontiguousarray(T_cam_world[:3, :3]))
    return rvec.reshape(3, 1), T_cam_world[:3, 3].reshape(3, 1).copy()


def _T_world_cam_from_rodrigues(rvec: F64, tvec: F64) -> F64:
    R_cw, _ = cv2.Rodrigues(rvec)
    T = np.eye(4)
    T[:3, :3] = R_cw.T
    T[:3, 3] = -R_cw.T @ tvec.reshape(3)
    return T


def project(T_world_cam: F64, X_world: F64, K: Intrinsics) -> F64:
    """(N, 2) pixels of world points (N, 3) seen from ``T_world_cam`` (NaN behind the camera)."""
    R = T_world_cam[:3, :3]
    Xc = (X_world - T_world_cam[:3, 3]) @ R
    z = Xc[:, 2]
    with np.errstate(divide="ignore", invalid="ignore"):
        zi = np.where(z > 1e-9, 1.0 / z, np.nan)
    return np.stack([K.fx * Xc[:, 0] * zi + K.cx, K.fy * Xc[:, 1] * zi + K.cy], axis=1)


def in_view(uv: F64, K: Intrinsics, border_px: int) -> NDArray[np.bool_]:
    """(N,) whether pixels (N, 2) are finite and at least ``border_px`` inside the image."""
    b = border_px
    return (
        np.all(np.isfinite(uv), axis=1)
        & (uv[:, 0] >= b)
        & (uv[:, 0] <= K.width_px - 1 - b)
        & (uv[:, 1] >= b)
        & (uv[:, 1] <= K.height_px - 1 - b)
    )


def tolerance_px(T_world_cam: F64, X_world: F64, K: Intrinsics, cfg: AnchoredConfig) -> F64:
    """(N,) inlier tolerance per point, pixels: KLT noise plus the point's metric uncertainty seen at its depth."""
    z = (X_world - T_world_cam[:3, 3]) @ T_world_cam[:3, 2]
    z = np.maximum(z, cfg.min_depth_m)
    return cfg.ransac_reproj_px + K.fx * cfg.point_sigma_m / z


def residual_px(T_world_cam: F64, X_world: F64, uv: F64, K: Intrinsics) -> F64:
    """(N,) reprojection error of world points (N, 3) against pixels (N, 2), pixels (inf behind the camera)."""
    err = np.linalg.norm(project(T_world_cam, X_world, K) - uv, axis=1)
    return np.where(np.isfinite(err), err, np.inf)


def ransac_pose(
    obj: F64, img: F64, T_guess: F64, K: Intrinsics, cfg: AnchoredConfig
) -> tuple[F64 | None, str]:
    """PnP-RANSAC from ``T_guess`` (threshold: the median tolerance of the points), then LM on its inliers.

    Args:
        obj: (N, 3) world points.
        img: (N, 2) their pixels in the current frame.
        T_guess: (4, 4) initial ``T_world_cam``.
        K: the camera.
        cfg: RANSAC iterations and confidence, ``min_inliers``, the tolerance parameters.

    Returns:
        (``T_world_cam``, ``"ok"``), or (None, ``"pnp_failed"``) when RANSAC finds no pose with
        ``min_inliers`` inliers.
    """
    obj = np.ascontiguousarray(obj, dtype=np.float64)
    img = np.ascontiguousarray(img, dtype=np.float64)
    thr = float(np.median(tolerance_px(T_guess, obj, K, cfg)))
    rvec, tvec = _rodrigues_from_T_cam_world(np.linalg.inv(T_guess))
    try:
        ok, rvec, tvec, inl = cv2.solvePnPRansac(
            obj,
            img,
            K.K_px,
            None,
            rvec=rvec,
            tvec=tvec,
            useExtrinsicGuess=True,
            iterationsCount=cfg.ransac_iterations,
            reprojectionError=thr,
            confidence=cfg.ransac_confidence,
            flags=cv2.SOLVEPNP_ITERATIVE,
        )
    except cv2.error:  # degenerate configurations
        ok, inl = False, None
    if not ok or inl is None or len(inl) < cfg.min_inliers:
        return None, "pnp_failed"
    inl = inl.ravel()
    rvec, tvec = cv2.solvePnPRefineLM(obj[inl], img[inl], K.K_px, None, rvec, tvec)
    return _T_world_cam_from_rodrigues(rvec, tvec), "ok"


def refine_pose(obj: F64, img: F64, T_init: F64, K: Intrinsics) -> F64:
    """LM refinement of ``T_world_cam`` (4, 4) on inlier correspondences: world points (N, 3), pixels (N, 2)."""
    rvec, tvec = _rodrigues_from_T_cam_world(np.linalg.inv(T_init))
    rvec, tvec = cv2.solvePnPRefineLM(
        np.ascontiguousarray(obj, dtype=np.float64),
        np.ascontiguousarray(img, dtype=np.float64),
        K.K_px,
        None,
        rvec,
        tvec,
    )
    return _T_world_cam_from_rodrigues(rvec, tvec)


def refine_with_prior(
    obj: F64,
    img: F64,
    T_prior: F64,
    sigma_t_m: float,
    sigma_r_rad: float,
    K: Intrinsics,
    sigma_px: float = 1.0,
    iterations: int = 8,
) -> F64:
    """``T_world_cam`` (4, 4) from few correspondences and a pose prior: Gauss-Newton on SE(3).

    Minimises the Huber-robust reprojection errors of world points ``obj`` (N, 3) at pixels ``img``
    (N, 2) (scale ``sigma_px``) plus the prior term ``|log(T_prior^-1 T)|`` with standard deviations
    ``sigma_t_m`` (translation) and ``sigma_r_rad`` (rotation), starting at ``T_prior``. With many
    points the data decide; with few (a plain surface filling the view) the prior holds the poorly
    seen directions where the constant-velocity motion puts them.

    Written here because OpenCV's PnP refiners take no prior; the increments are in the camera frame
    (``T <- T exp(delta)``, ``delta = (v, omega)``).
    """
    T = np.array(T_prior, dtype=np.float64)
    w_prior = np.concatenate([np.full(3, 1.0 / max(sigma_t_m, 1e-9)), np.full(3, 1.0 / max(sigma_r_rad, 1e-9))])
    for _ in range(iterations):
        R, t = T[:3, :3], T[:3, 3]
        Xc = (obj - t) @ R
        z = np.maximum(Xc[:, 2], 1e-6)
        u = K.fx * Xc[:, 0] / z + K.cx
        v = K.fy * Xc[:, 1] / z + K.cy
        r = np.stack([u - img[:, 0], v - img[:, 1]], axis=1) / sigma_px  # (N, 2)
        Jp = np.zeros((len(obj), 2, 3))
        Jp[:, 0, 0] = K.fx / z
        Jp[:, 0, 2] = -K.fx * Xc[:, 0] / z**2
        Jp[:, 1, 1] = K.fy / z
        Jp[:, 1, 2] = -K.fy * Xc[:, 1] / z**2
        # d Xc / d delta = [-I, hat(Xc)] for T <- T exp(delta)
        dX = np.concatenate([np.broadcast_to(-np.eye(3), (len(obj), 3, 3)), hat_batch(Xc)], axis=2)
        J = np.einsum("nij,njk->nik", Jp, dX) / sigma_px  # (N, 2, 6)
        norm = np.linalg.norm(r, axis=1)
        w = np.where(norm <= 1.0, 1.0, 1.0 / np.maximum(norm, 1e-12))  # Huber at 1 sigma
        H = np.einsum("n,nik,nil->kl", w, J, J)
        g = np.einsum("n,nik,ni->k", w, J, r)
        e = se3_log(inverse(T_prior) @ T)  # prior residual (identity Jacobian near the prior)
        H += np.diag(w_prior**2)
        g += w_prior**2 * e
        delta = -np.linalg.solve(H, g)
        T = T @ se3_exp(delta)
        if float(np.linalg.norm(delta)) < 1e-9:
            break
    return T


def refine_rgbd(
    obj: F64, img: F64, z_meas: F64, T_init: F64, K: Intrinsics, sigma_px: float, sigma_z: F64, iterations: int = 5
) -> F64:
    """``T_world_cam`` (4, 4) from world points ``obj`` (N, 3) seen at pixels ``img`` (N, 2) with measured
    depths ``z_meas`` (N,) (NaN = none): Gauss-Newton on the reprojection errors (scale ``sigma_px``)
    and the depth errors (scale ``sigma_z`` (N,), metres), Huber at one scale, from ``T_init``."""
    T = np.array(T_init, dtype=np.float64)
    has_z = np.isfinite(z_meas)
    for _ in range(iterations):
        R, t = T[:3, :3], T[:3, 3]
        Xc = (obj - t) @ R
        z = np.maximum(Xc[:, 2], 1e-6)
        r_px = np.stack([K.fx * Xc[:, 0] / z + K.cx - img[:, 0], K.fy * Xc[:, 1] / z + K.cy - img[:, 1]], 1) / sigma_px
        Jp = np.zeros((len(obj), 3, 3))
        Jp[:, 0, 0] = K.fx / z / sigma_px
        Jp[:, 0, 2] = -K.fx * Xc[:, 0] / z**2 / sigma_px
        Jp[:, 1, 1] = K.fy / z / sigma_px
        Jp[:, 1, 2] = -K.fy * Xc[:, 1] / z**2 / sigma_px
        Jp[:, 2, 2] = np.where(has_z, 1.0 / sigma_z, 0.0)
        r = np.concatenate([r_px, np.where(has_z, (Xc[:, 2] - z_meas) / sigma_z, 0.0)[:, None]], axis=1)  # (N, 3)
        dX = np.concatenate([np.broadcast_to(-np.eye(3), (len(obj), 3, 3)), hat_batch(Xc)], axis=2)
        J = np.einsum("nij,njk->nik", Jp, dX)  # (N, 3, 6)
        a = np.abs(r)
        w = np.where(a <= 1.0, 1.0, 1.0 / np.maximum(a, 1e-12))  # Huber per residual
        H = np.einsum("ni,nik,nil->kl", w, J, J)
        g = np.einsum("ni,nik,ni->k", w, J, r)
        delta = -np.linalg.solve(H + 1e-9 * np.eye(6), g)
        T = T @ se3_exp(delta)
        if float(np.linalg.norm(delta)) < 1e-10:
            break
    return T


def hat_batch(x: F64) -> F64:
    """(N, 3, 3) skew matrices of vectors (N, 3) (``hat`` of each)."""
    out = np.zeros((len(x), 3, 3))
    out[:, 0, 1], out[:, 0, 2] = -x[:, 2], x[:, 1]
    out[:, 1, 0], out[:, 1, 2] = x[:, 2], -x[:, 0]
    out[:, 2, 0], out[:, 2, 1] = -x[:, 1], x[:, 0]
    return out
