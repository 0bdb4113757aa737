"""Wrist plans for a forearm that swings but does not roll (beyond the paper).

The authors' mapping solves the 2R wrist for the camera pose at the trigger: it puts the fingers'
closing direction on the grasp baseline *with the forearm where it is now*, and the rotation left
(about the closing axis) is for the user's arm. But a user in a socket cannot pronate or supinate:
the forearm *swings* (elbow, shoulder: any rotation about an axis across its long axis) and barely
*rolls* about that axis. Whenever the closing axis is not perpendicular to the forearm, the rotation
left by the authors' mapping has a roll part that the user cannot make (in the simulated trials,
``docs/trials.md``, byogg's GSR fell from 0.88 to 0.70 when the simulated user could not roll).

This module plans the wrist for the forearm pose *at the grasp*: the hand reaches the grasp
orientation when the user swings the forearm by some ``S`` (axis perpendicular to the forearm) and
the wrist is at ``(ps, fe)``::

    R_world_forearm  exp(swing)  Ry(ps) Rz(-fe)  R_ee_grasp  =  R_world_grasp        (forearm frame: y along it)

For every FE this has exactly one solution (the swing-twist decomposition of
``N(fe) = R_world_forearm^T R_world_grasp R_ee_grasp^T Rz(fe)`` about the forearm axis ``y``: the twist is
PS, the rest is the swing), so the plans are a one-parameter family over the FE range, times the two
symmetric grasps (closing axis reversed). :func:`forearm_plans` evaluates the family on an FE grid in
closed form with quaternions (no iteration); :mod:`byogg.hand.hannes` picks the plan with the least
swing plus a penalty on the roll that the mapping rules (limits, the right-hand fold, the
always-pinch rule) would leave.

Conventions as :mod:`byogg.hand.hannes`: ``R_a_b`` maps b- to a-coordinates, radians inside.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from byogg.errors import ShapeError

__all__ = ["ForearmPlans", "forearm_plans"]

F64 = NDArray[np.float64]
_FLIP = np.diag([-1.0, -1.0, 1.0])  # the symmetric grasp: closing axis and binormal reversed, approach kept


@dataclass(frozen=True, slots=True)
class ForearmPlans:
    """The plan family of N grasps: arrays (N, 2, F) over (grasp, symmetric variant, FE grid value).

    Attributes:
        fe_rad: (F,) the FE grid, radians (inside the FE limits).
        ps_rad: (N, 2, F) PS of each plan (the twist about the forearm), radians in (-pi, pi].
        swing_rad: (N, 2, F) angle of the forearm swing each plan needs, radians in [0, pi].
    """

    fe_rad: F64
    ps_rad: F64
    swing_rad: F64


def forearm_plans(
    R_world_grasp: F64, R_world_forearm: F64, R_ee_grasp: F64, fe_grid_rad: F64
) -> ForearmPlans:
    """Every (PS, swing) plan for grasps ``R_world_grasp`` over ``fe_grid_rad``.

    Args:
        R_world_grasp: (N, 3, 3) grasp rotations, world (columns: closing axis, binormal, approach).
        R_world_forearm: (3, 3) forearm (wrist base) rotation now, world; its y column is the forearm axis.
        R_ee_grasp: (3, 3) the hand's grasp frame in the hand (end-effector) frame.
        fe_grid_rad: (F,) FE values to evaluate, radians.

    Returns:
        :class:`ForearmPlans`; variant 1 is the symmetric grasp ``R_world_grasp @ diag(-1, -1, 1)``.
    """
    from scipy.spatial.transform import Rotation

    Rg = np.asarray(R_world_grasp, dtype=np.float64)
    if Rg.ndim != 3 or Rg.shape[1:] != (3, 3):
        raise ShapeError(
            f"R_world_grasp: expected shape (N, 3, 3), got {Rg.shape}", expected=(3, 3), actual=Rg.shape
        )
    Rf = np.asarray(R_world_forearm, dtype=np.float64)
    Rh = np.asarray(R_ee_grasp, dtype=np.float64)
    for name, M in (("R_world_forearm", Rf), ("R_ee_grasp", Rh)):
        if M.shape != (3, 3):
            raise ShapeError(f"{name}: expected shape (3, 3), got {M.shape}", expected=(3, 3), actual=M.shape)
    fe = np.asarray(fe_grid_rad, dtype=np.float64).reshape(-1)
    # A = R_wf^T R_wg R_eg^T for both variants: (N, 2, 3, 3); N(fe) = A Rz(fe)
    targets = np.stack([Rg, Rg @ _FLIP], axis=1)
    A = np.einsum("ji,nvjk->nvik", Rf, targets) @ Rh.T
    # quaternions (x, y, z, w), the order of byogg.geometry.se3: each (N, 2)
    x, y, z, w = np.moveaxis(
        Rotation.from_matrix(A.reshape(-1, 3, 3)).as_quat().reshape(*A.shape[:2], 4), -1, 0
    )
    c, s = np.cos(fe / 2.0), np.sin(fe / 2.0)  # (F,)
    # Hamilton product q_A (w, x, y, z) * q_Rz(fe) (c, 0, 0, s): only w' and y' are needed
    w2 = w[..., None] * c - z[..., None] * s
    y2 = y[..., None] * c - x[..., None] * s
    # q = swing * twist(y): the twist is (w', 0, y', 0) normalised, so PS = 2 atan2(y', w') and the swing
    # angle is 2 acos |(w', y')|
    ps = 2.0 * np.arctan2(y2, w2)
    ps = (ps + np.pi) % (2.0 * np.pi) - np.pi
    swing = 2.0 * np.arccos(np.clip(np.hypot(w2, y2), 0.0, 1.0))
    return ForearmPlans(fe_rad=fe, ps_rad=ps, swing_rad=swing)
