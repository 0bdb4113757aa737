"""Parameters of the Hannes hand model: kinematics, limits, command maps, mapping rules, wrist plan, IK.

One flat dataclass, so ``HAND.make_config("hannes", params)`` and a TOML ``[hand] params = {...}`` table
set any field by name. Defaults are the authors' operating point (their ``src/yarp-app/configs/default.yaml``)
unless a field says otherwise.
"""

from __future__ import annotations

import math
import numbers
from collections.abc import Iterable
from dataclasses import dataclass, fields
from typing import Any

from byogg.hand.ik import STOP_RULES, OrientationIKConfig
from byogg.validate import (
    check_bool,
    check_finite,
    check_int,
    check_one_of,
    check_pair,
    check_positive,
    check_range,
    fail,
)

__all__ = ["ALTERNATIVE_RULES", "ROUNDING_RULES", "WRIST_PLANS", "HannesConfig"]

ALTERNATIVE_RULES = ("axis_x", "xz_norm", "angle", "ik")
WRIST_PLANS = ("camera", "forearm_swing")
ROUNDING_RULES = ("nearest", "truncate")

_P = "hand.hannes."  # the prefix of every field name in an error message

_FLOAT_FIELDS = (
    "L1_m",
    "L2_m",
    "narrow_grasp_width_m",
    "executable_wps_tol_deg",
    "plan_fe_step_deg",
    "plan_roll_weight",
    "plan_max_swing_deg",
    "plan_fe_weight",
    "grasp_correction_rz_deg",
    "grasp_correction_ry_deg",
    "ik_dt_s",
    "ik_tol_rad",
    "home_wps_deg",
    "home_wfe_deg",
    "pose_rotation_tol",
)
_BOOL_FIELDS = ("narrow_grasp_zero_wps", "right_hand_fold_wps", "try_flipped_alternative", "executable_within_limits")


def _numbers(what: str, value: Any, n: int) -> tuple[float, ...]:
    """``value`` as a tuple of ``n`` finite floats (a list from TOML or the command line becomes a tuple)."""
    items = tuple(value) if isinstance(value, Iterable) and not isinstance(value, str | bytes) else ()
    if len(items) != n:
        fail(what, f"{n} numbers", value)
    for i, v in enumerate(items):
        check_finite(f"{what}[{i}]", v)
    return tuple(float(v) for v in items)


def _integer(what: str, value: Any, lo: int | None = None, hi: int | None = None) -> int:
    """An integer in ``[lo, hi]``; an integral float (``100.0``, from JSON or a command line) counts as one."""
    if isinstance(value, numbers.Real) and not isinstance(value, bool) and math.isfinite(value):
        if float(value).is_integer():
            value = int(value)
    check_int(what, value, min_value=lo, max_value=hi)
    return int(value)


def _increasing(what: str, value: Any, *, lo: float | None = None) -> tuple[float, float]:
    """A pair ``(low, high)`` of floats with ``low < high`` (and ``low >= lo``)."""
    check_pair(what, value, strict=True, lo=lo)
    a, b = _numbers(what, value, 2)
    return a, b


def _int_range(what: str, value: Any) -> tuple[int, int]:
    """A pair ``(low, high)`` of integers with ``low < high``."""
    a, b = _increasing(what, value)
    return _integer(f"{what}[0]", a), _integer(f"{what}[1]", b)


@dataclass(frozen=True, slots=True, kw_only=True)
class HannesConfig:
    """Hannes wrist/hand model and mapping parameters (defaults: the authors' ``default.yaml``).

    Kinematics:
        L1_m: offset of the FE axis along the forearm from the PS axis origin (authors 0 mm).
        L2_m: FE axis to hand frame along the forearm (authors 80 mm, marked TODO by them).
        eul_e2c_deg: hand -> camera rotation as intrinsic Euler angles (z, y, x), degrees
            (authors ``robot.eul_e2c_deg``: z 90, y 90, x -15).
        t_e2c_m: camera origin in the hand frame, metres (authors -20 mm, marked TODO; it does not
            affect the rotation-only mapping).

    Limits and command maps (linear, both ends inclusive):
        wps_limits_deg: PS joint limits, degrees (model angles).
        wps_cmd_limits: PS command range matching ``wps_limits_deg`` (integers).
        wfe_limits_deg: FE joint limits, degrees.
        wfe_cmd_limits: FE command range matching ``wfe_limits_deg``.
        fingers_cmd_limits: (open, closed) finger command, integers, open < closed
            (authors ``fingers.limits.range``: 0 .. 70).

    Width -> finger command map:
        fingers_map_width_m: (narrowest, widest) grasp width of the linear map, metres; widths outside
            are clamped into it first.
        fingers_map_cmd: finger command at those two widths. The authors' code computes
            ``95 - 875 w`` (w in m: 95 at 0 m, 25 at 0.08 m, ``fing_off`` 25), which for w < 0.0286 m
            exceeds their own 70 limit of ``fingers.limits.range``. The map is kept as the default but
            its output is ALWAYS clamped to ``fingers_cmd_limits`` (narrow grasps -> 70 = closed).
            Must be non-increasing (a wider grasp never gives a more closed hand).

    Rules (:mod:`byogg.hand.hannes.rules`):
        narrow_grasp_zero_wps: authors' "always pinch": a grasp narrower than ``narrow_grasp_width_m``
            forces WPS = 0 deg (command 0 with the default symmetric map).
        narrow_grasp_width_m: threshold, metres (authors: 30 % of 0.08 m = 0.024 m).
        right_hand_fold_wps: authors' right-hand rule: WPS becomes ``-|WPS|`` (only the [-100, 0] half of
            the range is used) whatever the IK found. On by default like the authors; it means the
            commanded PS differs from the IK solution whenever that is positive (the IK result is kept
            in ``HandCommand.ik``).
        executable_wps_tol_deg: beyond the authors: with the right-hand rule on, a grasp whose IK PS is
            above this (degrees) is *not executable as planned* (:meth:`HannesHand.executable_mask`): the
            fold turns the wrist by twice the PS about the forearm, so the fingers close across a mirrored
            axis. Default 15 deg (a fold error of at most 30 deg). Used only by the executable preference
            of the selection, never by the mapping itself.
        executable_within_limits: also count a grasp as not executable when the wrist angles that align
            the fingers with it (closed form) lie beyond the PS/FE joint limits (the IK then stops at a
            limit with the closing axis off). Off by default (a sensitivity option).

    Wrist plan (beyond the paper; :mod:`byogg.hand.hannes.plans`):
        wrist_plan: ``"camera"`` (the authors': the IK below, for the camera pose at the trigger, with the
            forearm where it is) or ``"forearm_swing"`` (the wrist angles with which the hand reaches the
            grasp once the user *swings* the forearm, without rolling it about its own axis, which a socket
            does not allow; of that one-parameter family over FE, the plan with the least
            ``swing + plan_roll_weight * roll + plan_fe_weight * |FE - FE of the camera plan|``, where roll
            is the turn about the forearm that the rules would still leave: PS beyond its limits, the
            right-hand fold of a positive PS, the always-pinch PS = 0).
        plan_fe_step_deg: FE grid step of the ``"forearm_swing"`` family, degrees.
        plan_roll_weight: weight of the roll left against the swing (a user swings easily and barely
            rolls).
        plan_max_swing_deg: with ``"forearm_swing"``, a grasp whose best plan needs more swing than this is
            not executable (:meth:`HannesHand.executable_mask`); the mapping still plans it.
        plan_fe_weight: weight (per radian) of the plan's FE distance from the camera plan's FE, so the
            plan stays near the forearm motion the authors' mapping asks for.

    Desired camera orientation:
        grasp_correction_rz_deg, grasp_correction_ry_deg: ``R_des = R_cam^T R_grasp Rz(gamma) Ry(beta)``
            (paper: gamma = -90 deg, beta = -45 deg), so that desired camera y = grasp baseline and
            desired optical axis = (gripper y + approach) / sqrt(2).
        try_flipped_alternative: also consider ``R_des Rz(180 deg)`` (the same optical axis, the
            baseline reversed: a parallel-jaw grasp is symmetric).
        alternative_rule: how to choose between the two, from the axis-angle ``theta r`` of each in the
            current camera frame: ``"xz_norm"`` (default: smaller ``|(theta r_x, theta r_z)|``, exactly the
            error the loop has to remove), ``"axis_x"`` (the authors' rule: smaller ``|theta r_x|``; it
            ignores the z part, which is mostly PS, so it often picks the variant that needs PS beyond
            its limits), ``"angle"`` (smaller total angle, which also counts the uncontrollable y part)
            or ``"ik"`` (solve both and keep the converged / lower residual / smaller joint motion one;
            twice the cost). Measured on 300 random grasps with approach within 60 deg of the optical
            axis: IK success 0.59 (xz_norm), 0.57 (angle), 0.40 (axis_x), 0.59 (ik).

    IK (:class:`byogg.hand.ik.OrientationIKConfig`):
        ik_gains_per_s: (PS, FE) gains lambda, 1/s (authors ``ps.lmbda``, ``fe.lmbda`` = 40).
        ik_dt_s: integration step, s (authors 1/1000).
        ik_max_steps: step budget (authors ``max-steps`` 200).
        ik_tol_rad: convergence threshold on ``|(theta r_x, theta r_z)|`` (authors ``conv-thresh`` 0.001).
        ik_stop_rule: ``"fixed_steps"`` (authors' ``criteria: max-steps``) or ``"tol"``.

    Home:
        home_wps_cmd, home_wfe_cmd, home_fingers_cmd: home command (authors: PS 0, FE 50, hand 0).
        home_wps_deg, home_wfe_deg: model angles of the home pose, the IK start when no wrist reading
            is given (authors ``home_configuration``: PS 1 deg, FE 6.35 deg, "computed by checking
            ticks, not fully precise"). Note the authors' linear FE map sends command 50 to -8 deg, not
            6.35 deg: the two home descriptions disagree; both are kept as given.

    Misc:
        command_rounding: ``"nearest"`` (default) or ``"truncate"`` (toward zero: the authors' ``int()``).
        pose_rotation_tol: largest accepted deviation of the singular values of the rotation block of
            ``T_world_cam`` from 1 (it is then projected onto SO(3)); beyond it the pose is treated as
            invalid and the home command is returned.
    """

    L1_m: float = 0.0
    L2_m: float = 0.08
    eul_e2c_deg: tuple[float, float, float] = (90.0, 90.0, -15.0)
    t_e2c_m: tuple[float, float, float] = (-0.02, 0.0, 0.0)

    wps_limits_deg: tuple[float, float] = (-90.0, 90.0)
    wps_cmd_limits: tuple[int, int] = (-100, 100)
    wfe_limits_deg: tuple[float, float] = (-49.0, 33.0)
    wfe_cmd_limits: tuple[int, int] = (0, 100)
    fingers_cmd_limits: tuple[int, int] = (0, 70)

    fingers_map_width_m: tuple[float, float] = (0.0, 0.08)
    fingers_map_cmd: tuple[float, float] = (95.0, 25.0)

    narrow_grasp_zero_wps: bool = True
    narrow_grasp_width_m: float = 0.024
    right_hand_fold_wps: bool = True
    executable_wps_tol_deg: float = 15.0
    executable_within_limits: bool = False

    wrist_plan: str = "camera"
    plan_fe_step_deg: float = 0.5
    plan_roll_weight: float = 3.0
    plan_max_swing_deg: float = 45.0
    plan_fe_weight: float = 1.0

    grasp_correction_rz_deg: float = -90.0
    grasp_correction_ry_deg: float = -45.0
    try_flipped_alternative: bool = True
    alternative_rule: str = "xz_norm"

    ik_gains_per_s: tuple[float, float] = (40.0, 40.0)
    ik_dt_s: float = 1e-3
    ik_max_steps: int = 200
    ik_tol_rad: float = 1e-3
    ik_stop_rule: str = "fixed_steps"

    home_wps_cmd: int = 0
    home_wfe_cmd: int = 50
    home_fingers_cmd: int = 0
    home_wps_deg: float = 1.0
    home_wfe_deg: float = 6.35

    command_rounding: str = "nearest"
    pose_rotation_tol: float = 1e-3

    def __post_init__(self) -> None:
        self._normalise()
        self._check_maps()
        self._check_rules_and_plan()
        self._check_ik()

    def _normalise(self) -> None:
        """Check the types and store every field in its canonical type (lists from TOML become tuples)."""
        set_ = object.__setattr__  # frozen
        for name in _FLOAT_FIELDS:
            check_finite(_P + name, getattr(self, name))
            set_(self, name, float(getattr(self, name)))
        for name in ("eul_e2c_deg", "t_e2c_m"):
            set_(self, name, _numbers(_P + name, getattr(self, name), 3))
        for name in _BOOL_FIELDS:
            check_bool(_P + name, getattr(self, name))
        set_(self, "wps_limits_deg", _increasing(_P + "wps_limits_deg", self.wps_limits_deg))
        set_(self, "wfe_limits_deg", _increasing(_P + "wfe_limits_deg", self.wfe_limits_deg))
        for name in ("wps_cmd_limits", "wfe_cmd_limits", "fingers_cmd_limits"):
            set_(self, name, _int_range(_P + name, getattr(self, name)))
        set_(self, "fingers_map_width_m", _increasing(_P + "fingers_map_width_m", self.fingers_map_width_m, lo=0.0))
        set_(self, "fingers_map_cmd", _numbers(_P + "fingers_map_cmd", self.fingers_map_cmd, 2))
        set_(self, "ik_gains_per_s", _numbers(_P + "ik_gains_per_s", self.ik_gains_per_s, 2))
        set_(self, "ik_max_steps", _integer(_P + "ik_max_steps", self.ik_max_steps, 1))
        for name, lim in (
            ("home_wps_cmd", self.wps_cmd_limits),
            ("home_wfe_cmd", self.wfe_cmd_limits),
            ("home_fingers_cmd", self.fingers_cmd_limits),
        ):
            set_(self, name, _integer(_P + name, getattr(self, name), *lim))

    def _check_maps(self) -> None:
        check_positive(_P + "L1_m", self.L1_m, allow_zero=True)
        check_positive(_P + "L2_m", self.L2_m, allow_zero=True)
        if self.fingers_map_cmd[0] < self.fingers_map_cmd[1]:
            fail(
                _P + "fingers_map_cmd",
                "(cmd at narrowest, cmd at widest) non-increasing "
                f"(open = {self.fingers_cmd_limits[0]} is the low end)",
                self.fingers_map_cmd,
            )
        check_range(_P + "home_wps_deg", self.home_wps_deg, *self.wps_limits_deg, unit="deg")
        check_range(_P + "home_wfe_deg", self.home_wfe_deg, *self.wfe_limits_deg, unit="deg")
        check_range(_P + "pose_rotation_tol", self.pose_rotation_tol, 0.0, 1.0, lo_open=True, hi_open=True)
        check_one_of(_P + "command_rounding", self.command_rounding, ROUNDING_RULES)

    def _check_rules_and_plan(self) -> None:
        check_positive(_P + "narrow_grasp_width_m", self.narrow_grasp_width_m, allow_zero=True)
        check_positive(_P + "executable_wps_tol_deg", self.executable_wps_tol_deg, allow_zero=True)
        check_one_of(_P + "wrist_plan", self.wrist_plan, WRIST_PLANS)
        check_range(_P + "plan_fe_step_deg", self.plan_fe_step_deg, 0.01, 10.0, unit="deg")
        check_positive(_P + "plan_fe_weight", self.plan_fe_weight, allow_zero=True)
        check_positive(_P + "plan_roll_weight", self.plan_roll_weight, allow_zero=True)
        check_range(_P + "plan_max_swing_deg", self.plan_max_swing_deg, 0.0, 180.0, lo_open=True, unit="deg")
        check_one_of(_P + "alternative_rule", self.alternative_rule, ALTERNATIVE_RULES)

    def _check_ik(self) -> None:
        for i, g in enumerate(self.ik_gains_per_s):
            check_positive(f"{_P}ik_gains_per_s[{i}]", g)
        check_positive(_P + "ik_dt_s", self.ik_dt_s)
        check_positive(_P + "ik_tol_rad", self.ik_tol_rad)
        check_one_of(_P + "ik_stop_rule", self.ik_stop_rule, STOP_RULES)

    def ik_config(self) -> OrientationIKConfig:
        """The :class:`OrientationIKConfig` these fields describe."""
        return OrientationIKConfig(
            gains_per_s=self.ik_gains_per_s,
            dt_s=self.ik_dt_s,
            max_steps=self.ik_max_steps,
            tol_rad=self.ik_tol_rad,
            stop_rule=self.ik_stop_rule,
            controlled_axes=(0, 2),
        )

    def as_dict(self) -> dict:
        """Plain dict of every field (tuples as lists), e.g. for ``byogg list`` or result files."""
        return {
            f.name: (list(v) if isinstance(v := getattr(self, f.name), tuple) else v) for f in fields(self)
        }
