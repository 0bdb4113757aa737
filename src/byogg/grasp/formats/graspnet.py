"""GraspNet-1Billion ``GraspGroup`` rows <-> :class:`GraspSet`.

A ``GraspGroup`` (graspnetAPI) is an (N, 17) float array, one row per grasp:
``[score, width, height, depth, R (3x3, row-major), t (3), object_id]``. In its gripper frame ``R`` the
approach is ``+x`` (``R[:, 0]``), the jaws close along ``y`` (``R[:, 1]``), ``z = x cross y``; ``t`` is the
grasp point, on the approach axis midway between the jaws, and the finger tips reach ``depth`` metres
past it along the approach (``t + depth * x``); ``width`` is the opening, ``height`` the finger size
along ``z``.

Mapping (drawn in ``docs/grasps.md``): ``a = R[:, 0]``, ``b = R[:, 1]``, ``widths_m = width``, and the
fingertips stay where they are: the Contact-GraspNet finger tips lie ``finger_tip_z_m`` (0.10527 m) from
the gripper base, its contact line ``base_to_contact_m`` (0.1034 m), so the gripper base is
``t + depth * a - 0.10527 a`` and ``contacts_m = t + (depth - 0.10527 + 0.1034) a - (width / 2) b``.
``height`` and ``object_id`` have no place in a GraspSet; :func:`to_graspnet` writes the given ones.
Rows wider than the convention's ``max_width_m`` are dropped (the gripper cannot open that far).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from byogg.errors import ShapeError
from byogg.grasp.formats.cgn import orthonormal_frames
from byogg.types import GraspConvention, GraspSet

__all__ = ["FINGER_TIP_M", "from_graspnet", "to_graspnet"]

FINGER_TIP_M = 0.10527
"""Contact-GraspNet (Panda) gripper base to finger tips along the approach, metres."""


def _rows(rows: ArrayLike) -> NDArray[np.float64]:
    g = np.asarray(rows, dtype=np.float64)
    if g.ndim == 1 and g.size == 17:
        g = g[None]
    if g.ndim != 2 or g.shape[1] != 17:
        raise ShapeError(f"GraspGroup: expected (N, 17) rows, got shape {g.shape}", expected="(N, 17)", actual=g.shape)
    return g


def from_graspnet(
    rows: ArrayLike, *, frame: str = "cam", convention: GraspConvention | None = None, finger_tip_m: float = FINGER_TIP_M
) -> GraspSet:
    """(N, 17) GraspGroup rows (camera frame) -> GraspSet (the mapping of the module docstring)."""
    conv = convention or GraspConvention()
    g = _rows(rows)
    R = g[:, 4:13].reshape(-1, 3, 3)
    a, b, ok = orthonormal_frames(R[:, :, 0], R[:, :, 1])
    w, depth, t = g[:, 1], g[:, 3], g[:, 13:16]
    ok &= np.isfinite(g).all(axis=1) & (w >= 0) & (w <= conv.max_width_m + 1e-9)
    c = t + (depth - finger_tip_m + conv.base_to_contact_m)[:, None] * a - 0.5 * w[:, None] * b
    return GraspSet(
        contacts_m=c[ok], approaches=a[ok], baselines=b[ok], widths_m=np.minimum(w[ok], conv.max_width_m),
        scores=np.clip(g[ok, 0], 0.0, 1.0), frame=frame, convention=conv,
    )


def to_graspnet(
    grasps: GraspSet,
    *,
    depth_m: float | ArrayLike = 0.02,
    height_m: float = 0.02,
    object_id: int = -1,
    finger_tip_m: float = FINGER_TIP_M,
) -> NDArray[np.float64]:
    """GraspSet -> (N, 17) GraspGroup rows; the fingertips stay put, so ``t = tips - depth_m * a``.

    Args:
        depth_m: the rows' ``depth`` (one value or (N,)); GraspNet-1Billion uses 0.01-0.04 m.
        height_m, object_id: written into every row.
    """
    n = len(grasps)
    a, b = grasps.approaches, grasps.baselines
    d = np.broadcast_to(np.asarray(depth_m, dtype=np.float64), (n,))
    tips = grasps.contacts_m + 0.5 * grasps.widths_m[:, None] * b + (finger_tip_m - grasps.convention.base_to_contact_m) * a
    R = np.stack([a, b, np.cross(a, b)], axis=2)
    out = np.empty((n, 17))
    out[:, 0], out[:, 1], out[:, 2], out[:, 3] = grasps.scores, grasps.widths_m, height_m, d
    out[:, 4:13] = R.reshape(n, 9)
    out[:, 13:16] = tips - d[:, None] * a
    out[:, 16] = object_id
    return out
