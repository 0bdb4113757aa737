"""Contact-GraspNet outputs <-> :class:`GraspSet` (byogg's representation is Contact-GraspNet's, ``docs/grasps.md``).

The original network returns, per grasp, the 4x4 gripper-base pose ``T = [b, a x b, a | c + (w/2) b -
0.1034 a]`` (``w`` the predicted contact offset, a width bin), the score, the contact point ``c`` (a point
of the input cloud) and the gripper opening ``o = min(w + extra_opening, gripper_width)``. byogg's
``widths_m`` is the opening ``o`` and ``contacts_m`` is ``c - ((o - w)/2) b``: the inner face of the first
jaw of the opened gripper (2.5 mm off the surface for the default extra opening 5 mm), so that
``GraspSet.poses()`` is ``T`` exactly and the contact sits ``base_to_contact_m`` (0.1034 m) along the
approach from the pose origin, as in the original.

Rows whose approach or baseline is degenerate (not finite, or of norm below 1e-6 before normalising) are
dropped; the rest are re-orthonormalised in float64 (baseline kept, approach made orthogonal to it).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from byogg.errors import ShapeError
from byogg.types import GraspConvention, GraspSet

__all__ = ["from_cgn_arrays", "from_cgn", "to_cgn", "orthonormal_frames"]


def orthonormal_frames(approaches: ArrayLike, baselines: ArrayLike) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.bool_]]:
    """(N, 3) x2 -> unit approach orthogonal to the unit baseline, unit baseline, rows kept (N,) bool."""
    a = np.asarray(approaches, dtype=np.float64).reshape(-1, 3)
    b = np.asarray(baselines, dtype=np.float64).reshape(-1, 3)
    nb = np.linalg.norm(b, axis=1)
    ok = np.isfinite(a).all(axis=1) & np.isfinite(b).all(axis=1) & (nb > 1e-6)
    b = b / np.where(ok, nb, 1.0)[:, None]
    a = a - np.einsum("ij,ij->i", a, b)[:, None] * b
    na = np.linalg.norm(a, axis=1)
    ok &= na > 1e-6
    return a / np.where(ok, na, 1.0)[:, None], b, ok


def from_cgn_arrays(
    *,
    contacts_m: ArrayLike,
    approaches: ArrayLike,
    baselines: ArrayLike,
    bin_widths_m: ArrayLike,
    openings_m: ArrayLike,
    scores: ArrayLike,
    frame: str = "cam",
    convention: GraspConvention | None = None,
) -> GraspSet:
    """A GraspSet from per-contact predictions (contact ``c``, ``a``, ``b``, offset ``w``, opening ``o``, score)."""
    conv = convention or GraspConvention()
    a, b, ok = orthonormal_frames(approaches, baselines)
    c = np.asarray(contacts_m, dtype=np.float64).reshape(-1, 3)
    w = np.asarray(bin_widths_m, dtype=np.float64).reshape(-1)
    o = np.asarray(openings_m, dtype=np.float64).reshape(-1)
    s = np.asarray(scores, dtype=np.float64).reshape(-1)
    if not (c.shape[0] == w.shape[0] == o.shape[0] == s.shape[0] == a.shape[0]):
        raise ShapeError(
            f"cgn grasps: expected equal lengths, got contacts {c.shape[0]}, approaches {a.shape[0]}, "
            f"widths {w.shape[0]}, openings {o.shape[0]}, scores {s.shape[0]}"
        )
    ok &= np.isfinite(c).all(axis=1) & np.isfinite(w) & np.isfinite(o) & np.isfinite(s)
    return GraspSet(
        contacts_m=(c - 0.5 * (o - w)[:, None] * b)[ok],
        approaches=a[ok],
        baselines=b[ok],
        widths_m=np.clip(o[ok], 0.0, conv.max_width_m),
        scores=np.clip(s[ok], 0.0, 1.0),
        frame=frame,
        convention=conv,
    )


def from_cgn(
    poses: ArrayLike,
    scores: ArrayLike,
    contacts_m: ArrayLike,
    openings_m: ArrayLike | None = None,
    *,
    extra_opening_m: float = 0.005,
    frame: str = "cam",
    convention: GraspConvention | None = None,
) -> GraspSet:
    """A GraspSet from the original's outputs (``pred_grasps_cam``, ``scores``, ``contact_pts``[, openings]).

    The offset ``w`` is read from the pose, ``w = 2 (t - c + 0.1034 a) . b``; without ``openings_m`` the
    opening is ``min(w + extra_opening_m, convention.max_width_m)``.
    """
    conv = convention or GraspConvention()
    T = np.asarray(poses, dtype=np.float64).reshape(-1, 4, 4)
    c = np.asarray(contacts_m, dtype=np.float64).reshape(-1, 3)
    a, b = T[:, :3, 2], T[:, :3, 0]
    w = 2.0 * np.einsum("ij,ij->i", T[:, :3, 3] - c + conv.base_to_contact_m * a, b)
    o = np.minimum(w + extra_opening_m, conv.max_width_m) if openings_m is None else np.asarray(openings_m, dtype=np.float64)
    return from_cgn_arrays(
        contacts_m=c, approaches=a, baselines=b, bin_widths_m=w, openings_m=o, scores=scores, frame=frame, convention=conv
    )


def to_cgn(grasps: GraspSet, *, extra_opening_m: float = 0.005) -> dict[str, NDArray[np.float64]]:
    """The original's outputs of a GraspSet: ``pred_grasps_cam`` (N, 4, 4), ``scores``, ``contact_pts``, ``gripper_openings``.

    The offset is ``w = opening - extra_opening_m`` (the original caps its width bins at
    ``gripper_width - extra_opening``, so every opening it reports is ``w + extra_opening``).
    """
    e = float(extra_opening_m)
    return {
        "pred_grasps_cam": grasps.poses(),
        "scores": grasps.scores.copy(),
        "contact_pts": grasps.contacts_m + 0.5 * e * grasps.baselines,
        "gripper_openings": grasps.widths_m.copy(),
    }
