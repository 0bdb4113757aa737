"""Pinhole intrinsics and OpenCV camera poses as pybullet's OpenGL matrices, and its z-buffer as metric depth.

Pure numpy (no pybullet import), so the mapping is testable on its own.

Conventions:

* Camera poses are ``T_world_cam`` (camera-to-world, (4, 4)) of an OpenCV camera (x right,
  y down, z forward), :mod:`byogg.geometry.se3`. The OpenGL camera looks along its -z with
  y up: ``R_cv_gl = diag(1, -1, -1)``; the view matrix is ``inv(T_world_cam @ diag(1, -1, -1, 1))``.
* OpenCV pixel ``(u, v)`` (column, row; pixel centres at integers) of a camera-frame point is
  ``u = fx x / z + cx``, ``v = fy y / z + cy``.
* pybullet's TinyRenderer maps normalised device coordinates to its pixel grid with the
  samples at integer screen positions and the rows flipped: column ``j`` samples
  ``x_ndc = 2 j / W - 1`` and row ``i`` samples ``y_ndc = 1 - 2 (i + 1) / H`` (measured on
  pybullet 3.2.7, and checked by ``tests/sim/test_pybullet_world.py`` on rendered discs). The
  projection below therefore uses ``x_ndc = 2 u / W - 1`` and ``y_ndc = 1 - 2 (v + 1) / H``, so
  a point lands on the pixel OpenCV's model gives.
* Matrices are returned row-major (the maths); pybullet takes them column-major: pass
  ``M.T.ravel()`` (:func:`gl_list`).
* The depth buffer holds OpenGL window depth ``d`` in [0, 1]; z-depth along the optical axis is
  ``far * near / (far - (far - near) * d)``.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from byogg.geometry.camera import Intrinsics
from byogg.geometry.se3 import inverse
from byogg.validate import check_positive, fail

__all__ = ["R_CV_GL", "projection_matrix", "view_matrix", "gl_list", "zbuffer_to_depth_m", "project_ndc_to_px"]

F64 = NDArray[np.float64]

#: rotation from the OpenGL camera frame to the OpenCV one (its own inverse)
R_CV_GL = np.diag([1.0, -1.0, -1.0])

# TinyRenderer's sample offsets (pixels) of column j and row i, see the module docstring
_U_OFFSET_PX = 0.0
_V_OFFSET_PX = 1.0


def projection_matrix(K: Intrinsics, near_m: float, far_m: float) -> F64:
    """(4, 4) OpenGL projection (row-major) that renders exactly with ``K`` on pybullet's TinyRenderer.

    Args:
        K: pinhole intrinsics and image size (pixels).
        near_m: near clipping plane, metres (> 0).
        far_m: far clipping plane, metres (> near_m).
    """
    check_positive("near_m", near_m)
    if not far_m > near_m:
        fail("far_m", f"> near_m ({near_m})", far_m)
    W, H = K.width_px, K.height_px
    n, f = float(near_m), float(far_m)
    P = np.zeros((4, 4))
    P[0, 0] = 2.0 * K.fx / W
    P[0, 2] = 1.0 - 2.0 * (K.cx + _U_OFFSET_PX) / W
    P[1, 1] = 2.0 * K.fy / H
    P[1, 2] = 2.0 * (K.cy + _V_OFFSET_PX) / H - 1.0
    P[2, 2] = -(f + n) / (f - n)
    P[2, 3] = -2.0 * f * n / (f - n)
    P[3, 2] = -1.0
    return P


def view_matrix(T_world_cam: F64) -> F64:
    """(4, 4) OpenGL view matrix (row-major, world to GL camera) of an OpenCV camera pose ``T_world_cam``."""
    T = np.asarray(T_world_cam, dtype=np.float64).copy()
    T[:3, :3] = T[:3, :3] @ R_CV_GL
    return inverse(T)


def gl_list(M: F64) -> list[float]:
    """A row-major (4, 4) matrix as the column-major list of 16 floats pybullet takes."""
    return [float(x) for x in np.asarray(M, dtype=np.float64).T.ravel()]


def project_ndc_to_px(P: F64, V: F64, points_world_m: F64, K: Intrinsics) -> F64:
    """Pixel coordinates ``(N, 2)`` (OpenCV: column, row) where TinyRenderer draws world points.

    The inverse of the sampling rule in the module docstring; used to check :func:`projection_matrix`
    against :meth:`Intrinsics.project`.
    """
    p = np.asarray(points_world_m, dtype=np.float64)
    clip = (P @ V @ np.c_[p, np.ones(len(p))].T).T
    ndc = clip[:, :3] / clip[:, 3:4]
    u = (ndc[:, 0] + 1.0) * K.width_px / 2.0 - _U_OFFSET_PX
    v = (1.0 - ndc[:, 1]) * K.height_px / 2.0 - _V_OFFSET_PX
    return np.stack([u, v], axis=1)


def zbuffer_to_depth_m(zbuf: NDArray[np.floating], near_m: float, far_m: float, *,
                       max_depth_m: float | None = None) -> NDArray[np.float32]:
    """OpenGL window depth (values in [0, 1]) -> z-depth in metres, float32.

    Pixels at the far plane (``d >= 1``, no surface) and, when ``max_depth_m`` is given, surfaces
    farther than it become 0 (the sequence contract's "no value").
    """
    d = np.asarray(zbuf, dtype=np.float64)
    n, f = float(near_m), float(far_m)
    with np.errstate(divide="ignore", invalid="ignore"):
        z = f * n / (f - (f - n) * d)
    bad = ~np.isfinite(z) | (d >= 1.0 - 1e-7) | (z <= 0)
    if max_depth_m is not None:
        bad |= z > max_depth_m
    return np.where(bad, 0.0, z).astype(np.float32)
