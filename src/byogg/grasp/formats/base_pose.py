"""Gripper base poses plus a gripper description (GraspGen and other generators) <-> :class:`GraspSet`.

Such a generator returns, per grasp, the 4x4 pose ``T_cam_base`` of its gripper's base (root link) and
a confidence; the gripper is described by which base axis points along the approach, which along the
closing direction, how far the contact line (the middle of the finger pads) is from the base along the
approach, and how wide the gripper opens. GraspGen's Franka Panda uses Contact-GraspNet's frame
(approach ``+z``, closing ``+x``, contact line 0.1034 m), which is the default :class:`BaseGripper`;
other grippers need their own numbers (from their description files).

Mapping (drawn in ``docs/grasps.md``): ``a = sign * T[:3, approach axis]``, ``b = sign * T[:3, closing
axis]``, the jaws' middle is ``m = origin + base_to_contact_m * a``, ``contacts_m = m - (w/2) b``. The
opening ``w`` is the given one, else the gripper's ``max_width_m`` (these generators output poses of a
fully open gripper). :func:`to_base_poses` writes the base frame back: the two named axes from ``a``
and ``b`` and the third completing a right-handed frame, the origin ``m - base_to_contact_m * a``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from byogg.errors import ConfigError, ShapeError
from byogg.grasp.formats.cgn import orthonormal_frames
from byogg.types import GraspConvention, GraspSet

__all__ = ["BaseGripper", "from_base_poses", "to_base_poses"]

_AXES = {"x": 0, "y": 1, "z": 2}


@dataclass(frozen=True, slots=True, kw_only=True)
class BaseGripper:
    """How a gripper's base frame relates to the grasp (defaults: Franka Panda, as GraspGen and Contact-GraspNet).

    Attributes:
        approach_axis: base axis along the approach, optionally signed ("z", "-x", ...).
        closing_axis: base axis along the closing direction (signed the same way).
        base_to_contact_m: base origin to the contact line along the approach, metres.
        max_width_m: the gripper's largest opening, metres.
    """

    approach_axis: str = "z"
    closing_axis: str = "x"
    base_to_contact_m: float = 0.1034
    max_width_m: float = 0.08

    def __post_init__(self) -> None:
        for name in ("approach_axis", "closing_axis"):
            v = getattr(self, name)
            if v.lstrip("+-") not in _AXES or len(v) > 2:
                raise ConfigError(f"gripper.{name}: expected one of x, y, z with an optional sign, got {v!r}")
        if self.approach_axis.lstrip("+-") == self.closing_axis.lstrip("+-"):
            raise ConfigError("gripper: approach_axis and closing_axis must be different axes")
        if not (0 < self.max_width_m < 1 and 0 <= self.base_to_contact_m < 1):
            raise ConfigError(f"gripper: expected 0 < max_width_m < 1 and 0 <= base_to_contact_m < 1, got {self.max_width_m}, {self.base_to_contact_m}")

    def axis(self, name: str) -> tuple[int, float]:
        v = getattr(self, name)
        return _AXES[v.lstrip("+-")], -1.0 if v.startswith("-") else 1.0


def from_base_poses(
    poses: ArrayLike,
    scores: ArrayLike,
    widths_m: ArrayLike | None = None,
    *,
    gripper: BaseGripper | None = None,
    frame: str = "cam",
) -> GraspSet:
    """(N, 4, 4) base poses, (N,) scores[, (N,) openings] -> GraspSet (convention from the gripper)."""
    g = gripper or BaseGripper()
    T = np.asarray(poses, dtype=np.float64)
    if T.ndim != 3 or T.shape[1:] != (4, 4):
        raise ShapeError(f"base poses: expected (N, 4, 4), got {T.shape}", expected="(N, 4, 4)", actual=T.shape)
    (ia, sa), (ib, sb) = g.axis("approach_axis"), g.axis("closing_axis")
    a, b, ok = orthonormal_frames(sa * T[:, :3, ia], sb * T[:, :3, ib])
    n = T.shape[0]
    w = np.full(n, g.max_width_m) if widths_m is None else np.asarray(widths_m, dtype=np.float64).reshape(n)
    s = np.asarray(scores, dtype=np.float64).reshape(n)
    ok &= np.isfinite(T[:, :3, 3]).all(axis=1) & np.isfinite(w) & np.isfinite(s) & (w >= 0) & (w <= g.max_width_m + 1e-9)
    mid = T[:, :3, 3] + g.base_to_contact_m * a
    d = GraspConvention()  # the selection centre stays as far behind the contact line as the Panda's (45 mm)
    centre = max(g.base_to_contact_m - (d.base_to_contact_m - d.base_to_centre_m), 0.0)
    conv = GraspConvention(base_to_contact_m=g.base_to_contact_m, base_to_centre_m=centre, max_width_m=g.max_width_m)
    return GraspSet(
        contacts_m=(mid - 0.5 * w[:, None] * b)[ok], approaches=a[ok], baselines=b[ok],
        widths_m=np.minimum(w[ok], g.max_width_m), scores=np.clip(s[ok], 0.0, 1.0), frame=frame, convention=conv,
    )


def to_base_poses(grasps: GraspSet, *, gripper: BaseGripper | None = None) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """GraspSet -> ``(poses (N, 4, 4) of the gripper's base, scores (N,), widths (N,))``."""
    g = gripper or BaseGripper()
    (ia, sa), (ib, sb) = g.axis("approach_axis"), g.axis("closing_axis")
    a, b = grasps.approaches, grasps.baselines
    n = len(grasps)
    T = np.tile(np.eye(4), (n, 1, 1))
    T[:, :3, ia], T[:, :3, ib] = sa * a, sb * b
    ic = 3 - ia - ib
    # the third axis completes a right-handed frame: e_ic = e_(ic+1) x e_(ic+2)
    T[:, :3, ic] = np.cross(T[:, :3, (ic + 1) % 3], T[:, :3, (ic + 2) % 3])
    mid = grasps.contacts_m + 0.5 * grasps.widths_m[:, None] * b
    T[:, :3, 3] = mid - g.base_to_contact_m * a
    return T, grasps.scores.copy(), grasps.widths_m.copy()
