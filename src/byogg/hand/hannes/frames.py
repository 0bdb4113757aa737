"""The rotations a wrist plan starts from: the camera's (checked, projected onto SO(3)) and the grasps'.

A grasp frame has columns ``(b_perp, a x b_perp, a)``: the closing axis (baseline made orthogonal to the
approach), the binormal and the approach ``a`` (world = F0 frame). Unusable inputs are values
(``None`` and the reason), never exceptions: the mapping then returns the home command.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

__all__ = ["camera_rotation", "grasp_rotation", "grasp_rotations"]

F64 = NDArray[np.float64]


def camera_rotation(T_world_cam: F64, tol: float) -> tuple[F64 | None, str]:
    """The rotation (3, 3) of a (4, 4) camera pose projected onto SO(3), or (None, why) when it is not
    finite or its singular values differ from 1 by more than ``tol`` (``pose_rotation_tol``)."""
    T = T_world_cam
    if not np.all(np.isfinite(T)):
        return None, "T_world_cam is not finite"
    R = T[:3, :3]
    if float(np.max(np.abs(R))) > 1.0 + tol:
        return None, "T_world_cam rotation has entries beyond 1: not a rotation"
    try:
        U, s, Vt = np.linalg.svd(R)
    except np.linalg.LinAlgError:
        return None, "T_world_cam rotation: SVD failed"
    if float(np.max(np.abs(s - 1.0))) > tol or np.linalg.det(U @ Vt) < 0:
        return None, f"T_world_cam rotation is not a rotation (singular values {np.round(s, 4).tolist()})"
    return U @ Vt, ""


def grasp_rotation(a: F64, b: F64) -> tuple[F64 | None, str]:
    """The grasp frame (3, 3) of an approach ``a`` (3,) and baseline ``b`` (3,) of any length, or
    (None, why) when they are not finite, zero or parallel."""
    if not (np.all(np.isfinite(a)) and np.all(np.isfinite(b))):
        return None, "grasp approach/baseline is not finite"
    sa, sb = float(np.max(np.abs(a))), float(np.max(np.abs(b)))
    if sa == 0.0 or sb == 0.0:
        return None, "grasp approach/baseline is zero"
    a = a / sa
    a = a / np.linalg.norm(a)
    b = b / sb
    b = b / np.linalg.norm(b)
    b_perp = b - float(a @ b) * a
    nb = float(np.linalg.norm(b_perp))
    if nb < 1e-6:
        return None, "grasp baseline is parallel to the approach"
    b_perp /= nb
    R = np.empty((3, 3))
    R[:, 0] = b_perp
    R[:, 1] = np.cross(a, b_perp)
    R[:, 2] = a
    return R, ""


def grasp_rotations(a: F64, b: F64) -> F64:
    """(N, 3, 3) grasp frames of approaches and baselines (N, 3) (those of a :class:`~byogg.types.GraspSet`:
    finite, unit, orthogonal)."""
    a = a / np.linalg.norm(a, axis=1, keepdims=True)
    b = b - np.einsum("ij,ij->i", a, b)[:, None] * a
    b = b / np.maximum(np.linalg.norm(b, axis=1, keepdims=True), 1e-12)
    return np.stack([b, np.cross(a, b), a], axis=2)
