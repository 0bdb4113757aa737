"""The Hannes mapping rules as pure functions (degrees and metres as named, arrays broadcast).

* :func:`ps_command_deg`: the PS the hand is commanded for a planned PS: the joint limits, the authors'
  "always pinch" (a grasp narrower than ``narrow_grasp_width_m`` gets PS 0) and their right-hand fold
  (PS becomes ``-|PS|``), in that order.
* :func:`wrist_command`: a solved wrist (PS before the rules, FE) and a width -> the clamped command.
* :func:`alternative_cost` / :func:`alternative_costs`: the cost by which ``alternative_rule`` chooses
  between a desired camera rotation and its 180-degree flip about the optical axis; :func:`ik_choice_key`
  and :func:`flip_by_reach` are the ``"ik"`` rule's choice (solved, and in closed form).
* :func:`executable_camera_plan`, :func:`executable_forearm_plan`: which grasps the hand executes as
  planned; :func:`forearm_plan_cost`: the cost by which the ``"forearm_swing"`` plan is chosen.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray
from scipy.spatial.transform import Rotation

from byogg.geometry.se3 import so3_log
from byogg.hand.hannes.config import HannesConfig
from byogg.hand.hannes.limits import clamp_command, fingers_cmd_from_width, linear_map
from byogg.hand.ik import OrientationIKResult
from byogg.types import HandCommand

__all__ = [
    "alternative_cost",
    "alternative_costs",
    "executable_camera_plan",
    "executable_forearm_plan",
    "flip_by_reach",
    "forearm_plan_cost",
    "ik_choice_key",
    "ps_command_deg",
    "wrist_command",
]

F64 = NDArray[np.float64]


def ps_command_deg(c: HannesConfig, ps_deg: F64, widths_m: F64) -> F64:
    """PS commanded for a planned (unfolded) PS, degrees: clipped to the limits, 0 for a narrow grasp
    (``narrow_grasp_zero_wps``), then ``-|PS|`` (``right_hand_fold_wps``). Arrays broadcast.

    Example:
        >>> c = HannesConfig()
        >>> ps_command_deg(c, np.array([40.0, -30.0, 120.0, 40.0]), np.array([0.05, 0.05, 0.05, 0.01]))
        array([-40., -30., -90.,  -0.])
    """
    out = np.clip(ps_deg, *c.wps_limits_deg)
    if c.narrow_grasp_zero_wps:
        out = np.where(widths_m < c.narrow_grasp_width_m, 0.0, out)
    if c.right_hand_fold_wps:
        out = -np.abs(out)
    return out


def wrist_command(
    c: HannesConfig, ps_deg: float, fe_deg: float, width_m: float, ik: OrientationIKResult
) -> HandCommand:
    """The command of a solved wrist: :func:`ps_command_deg` on PS, the linear maps, the limits."""
    # + 0.0: no negative zero
    ps_cmd = float(ps_command_deg(c, np.array(ps_deg), np.array(width_m))) + 0.0
    return clamp_command(
        c,
        linear_map(ps_cmd, c.wps_limits_deg, c.wps_cmd_limits),
        linear_map(fe_deg, c.wfe_limits_deg, c.wfe_cmd_limits),
        fingers_cmd_from_width(c, width_m),
        wps_deg=ps_cmd,
        wfe_deg=fe_deg,
        ik=ik,
    )


def alternative_cost(rule: str, R_cam_des: F64) -> float:
    """Cost of a desired camera rotation (3, 3) (in the current camera frame) under ``rule`` (not ``"ik"``),
    from its axis-angle ``w = theta r``: ``|w_x|`` (``"axis_x"``), ``|(w_x, w_z)|`` (``"xz_norm"``) or
    ``|w|`` (``"angle"``)."""
    w = so3_log(R_cam_des)
    if rule == "axis_x":
        return abs(float(w[0]))
    if rule == "xz_norm":
        return float(math.hypot(w[0], w[2]))
    return float(np.linalg.norm(w))


def alternative_costs(rule: str, R_cam_des: F64) -> F64:
    """:func:`alternative_cost` of rotations (N, 3, 3) -> (N,) (batched, by scipy's rotation vectors)."""
    w = Rotation.from_matrix(R_cam_des).as_rotvec()
    if rule == "axis_x":
        return np.abs(w[:, 0])
    if rule == "xz_norm":
        return np.hypot(w[:, 0], w[:, 2])
    return np.linalg.norm(w, axis=1)


def ik_choice_key(result: OrientationIKResult, q_start_rad: F64) -> tuple[bool, float, float]:
    """Sort key of the ``"ik"`` rule (smaller is better): converged first, then the lower residual, then
    the smaller joint motion from ``q_start_rad`` (2,)."""
    return (not result.success, result.residual, float(np.linalg.norm(result.q_rad - q_start_rad)))


def flip_by_reach(q_a: F64, q_b: F64, q_limits_rad: F64, q_start_rad: F64) -> NDArray[np.bool_]:
    """(N,) whether to take alternative b over a, the ``"ik"`` rule in closed form: the one whose wrist
    angles (N, 2) lie inside the limits (2, 2) first, then the one nearer ``q_start_rad`` once clipped;
    ties keep a."""
    lo, hi = q_limits_rad[:, 0], q_limits_rad[:, 1]

    def key(q: F64) -> tuple[NDArray[np.bool_], F64]:
        out = np.any((q < lo - 1e-9) | (q > hi + 1e-9), axis=1)
        return out, np.linalg.norm(np.clip(q, lo, hi) - q_start_rad, axis=1)

    (oa, da), (ob, db) = key(q_a), key(q_b)
    return (ob < oa) | ((ob == oa) & (db < da))


def executable_camera_plan(
    c: HannesConfig, ps_deg: F64, inside: NDArray[np.bool_], widths_m: F64
) -> NDArray[np.bool_]:
    """(N,) which grasps the camera plan executes as planned, from their unfolded PS (N,) degrees (nan:
    unknown, counted executable) and whether their wrist angles are inside the limits (N,).

    With ``right_hand_fold_wps`` a PS above ``executable_wps_tol_deg`` is folded to a mirrored closing axis
    (not executable) unless the grasp is narrow (``narrow_grasp_zero_wps``: PS 0 whatever the plan); with
    ``executable_within_limits`` a grasp outside the limits is not executable either.

    Example:
        >>> c = HannesConfig()
        >>> executable_camera_plan(c, np.array([40.0, -30.0, 40.0, np.nan]), np.ones(4, bool),
        ...                        np.array([0.05, 0.05, 0.01, 0.05])).tolist()
        [False, True, True, True]
    """
    ok = np.ones(len(ps_deg), dtype=bool)
    if c.right_hand_fold_wps:
        ok = ~(ps_deg > c.executable_wps_tol_deg)  # nan (unusable pose) -> executable
        if c.narrow_grasp_zero_wps:
            ok |= np.asarray(widths_m, dtype=np.float64) < c.narrow_grasp_width_m
    if c.executable_within_limits:
        ok &= inside
    return ok


def executable_forearm_plan(c: HannesConfig, roll_rad: F64, swing_rad: F64) -> NDArray[np.bool_]:
    """(N,) which ``"forearm_swing"`` plans the hand executes as planned: the rules leave at most twice
    ``executable_wps_tol_deg`` of roll (the fold's error of a PS at the tolerance) and the forearm swings at
    most ``plan_max_swing_deg``."""
    return (roll_rad <= math.radians(2.0 * c.executable_wps_tol_deg) + 1e-9) & (
        swing_rad <= math.radians(c.plan_max_swing_deg)
    )


def forearm_plan_cost(
    c: HannesConfig, swing_rad: F64, roll_rad: F64, fe_grid_rad: F64, fe_ref_rad: F64, fe_start_rad: float
) -> F64:
    """Cost of each ``"forearm_swing"`` plan (broadcast over (N, 2, F)): the swing, plus ``plan_roll_weight``
    times the roll the rules leave, plus ``plan_fe_weight`` times the FE distance from the camera plan's
    ``fe_ref_rad``, plus 1e-6 times the FE distance from the start (ties go to the FE nearer it)."""
    return (
        swing_rad
        + c.plan_roll_weight * roll_rad
        + c.plan_fe_weight * np.abs(fe_grid_rad - fe_ref_rad)
        + 1e-6 * np.abs(fe_grid_rad - fe_start_rad)
    )
