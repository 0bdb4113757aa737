"""The IIT Hannes hand: 2R wrist kinematics, grasp -> pre-shape mapping, command limits.

Sources: DESIGN.md §6; paper Methods "Mapping grasp candidates to the Hannes hand";
the authors' ``src/utils/hannes.py`` and ``src/yarp-app/configs/default.yaml`` as read in
``reference/byogg-reference-implementation.md`` §5.5/§6 and ``reference/hannes-and-trials.md`` §1.

Conventions (:mod:`byogg.geometry.se3`): column vectors, ``T_a_b`` maps b-coordinates to
a-coordinates, twists ordered ``(v, omega)``, radians and metres inside; degrees and integer
command units only at the command boundary (``wps_deg``, ``wps_cmd``).

Kinematic model (product of exponentials), joint vector ``q_rad = (q_ps, q_fe)``:

* base frame: y along the forearm; PS turns about base ``(0, 1, 0)`` through the origin;
* FE turns about ``(0, 0, -1)`` through ``(0, L1, 0)``;
* end effector (hand) at home: pure translation ``(0, L1 + L2, 0)``;
* so ``R_base_ee(q) = Ry(q_ps) Rz(-q_fe)``;
* camera on the hand: ``T_ee_cam`` = rotation ``Rz(90) Ry(90) Rx(-15)`` deg (intrinsic z-y-x Euler,
  the authors' ``active_matrix_from_intrinsic_euler_zyx``), offset ``(-0.02, 0, 0)`` m; its columns
  are the camera axes in the hand frame: x_c = (0, 0, -1), y_c = (-0.966, -0.259, 0),
  z_c (optical axis) = (-0.259, 0.966, 0).

Jacobians (6, 2), twist order ``(v, omega)``, named by the frame they are expressed in:
``jacobian_base`` (space Jacobian: ``[T_dot T^-1]`` in base coordinates, i.e. v is the velocity
of the body-fixed point at the base origin, not of the hand origin), ``jacobian_ee`` (body
Jacobian, hand frame, ``T^-1 T_dot``) and ``jacobian_cam`` (body twist of the camera frame,
``Ad(T_cam_ee) @ J_ee``).

Mapping (:meth:`HannesHand.map_grasp`): ``R_cam_des = R_wc^T R_world_grasp Rz(-90) Ry(-45)``
(with ``R_wc`` the rotation of ``T_world_cam``; the authors' no-encoder path used ``R_cw`` by
mistake, reference §5.5), optionally flipped 180 deg about the desired optical axis, solved
by :func:`byogg.hand.ik.solve_orientation` from the current wrist configuration. Only the
camera x and z rotation errors are controllable with two joints, so the loop places the
camera y axis (the fingers' closing direction) along the grasp baseline; the rotation about
that axis is what is left (reported as ``rotation_error_rad``).
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass, fields

import numpy as np
from numpy.typing import ArrayLike, NDArray

from byogg.errors import ConfigError, ShapeError
from byogg.geometry.se3 import hat, rot_x, rot_y, rot_z, so3_log
from byogg.hand.base import HAND
from byogg.hand.ik import STOP_RULES, OrientationIKConfig, OrientationIKResult, solve_orientation
from byogg.types import Grasp, GraspSet, HandCommand

__all__ = [
    "ALTERNATIVE_RULES",
    "ROUNDING_RULES",
    "WRIST_PLANS",
    "HannesConfig",
    "HannesLimits",
    "HannesKinematics",
    "HannesMapping",
    "HannesHand",
    "adjoint",
    "rotation_from_intrinsic_euler_zyx_deg",
]

log = logging.getLogger(__name__)

F64 = NDArray[np.float64]
_I3 = np.eye(3)
_I3.flags.writeable = False
ALTERNATIVE_RULES = ("axis_x", "xz_norm", "angle", "ik")
WRIST_PLANS = ("camera", "forearm_swing")
ROUNDING_RULES = ("nearest", "truncate")


def rotation_from_intrinsic_euler_zyx_deg(z_deg: float, y_deg: float, x_deg: float) -> F64:
    """Active rotation (3, 3) of intrinsic z-y-x Euler angles: ``Rz(z) @ Ry(y) @ Rx(x)``.

    Example:
        >>> np.round(rotation_from_intrinsic_euler_zyx_deg(90, 90, -15)[:, 2], 3)  # optical axis
        array([-0.259,  0.966,  0.   ])
    """
    return rot_z(math.radians(z_deg)) @ rot_y(math.radians(y_deg)) @ rot_x(math.radians(x_deg))


def adjoint(T: ArrayLike) -> F64:
    """Adjoint (6, 6) of a rigid transform for twists ordered ``(v, omega)``.

    ``xi_a = adjoint(T_a_b) @ xi_b`` re-expresses a twist given in frame b in frame a:
    ``[[R, hat(p) R], [0, R]]``.
    """
    T = np.asarray(T, dtype=np.float64)
    if T.shape != (4, 4):
        raise ShapeError(f"T: expected shape (4, 4), got {T.shape}", expected=(4, 4), actual=T.shape)
    R, p = T[:3, :3], T[:3, 3]
    Ad = np.zeros((6, 6))
    Ad[:3, :3] = R
    Ad[:3, 3:] = hat(p) @ R
    Ad[3:, 3:] = R
    return Ad


def _pair(value: object, name: str, *, as_int: bool = False, increasing: bool = True) -> tuple:
    try:
        vals = tuple(value)  # type: ignore[arg-type]
    except TypeError:
        raise ConfigError(f"hand.hannes.{name}: expected two numbers, got {value!r}") from None
    if len(vals) != 2:
        raise ConfigError(f"hand.hannes.{name}: expected two numbers, got {value!r}")
    try:
        out = tuple(float(v) for v in vals)
    except (TypeError, ValueError):
        raise ConfigError(f"hand.hannes.{name}: expected two numbers, got {value!r}") from None
    if not all(math.isfinite(v) for v in out):
        raise ConfigError(f"hand.hannes.{name}: expected finite numbers, got {value!r}")
    if as_int:
        if any(v != int(v) for v in out):
            raise ConfigError(f"hand.hannes.{name}: expected integers, got {value!r}")
        out = tuple(int(v) for v in out)
    if increasing and not out[0] < out[1]:
        raise ConfigError(f"hand.hannes.{name}: expected (low, high) with low < high, got {value!r}")
    return out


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

    Rules:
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

    Wrist plan (beyond the paper):
        wrist_plan: ``"camera"`` (the authors': the IK below, for the camera pose at the trigger, with the
            forearm where it is) or ``"forearm_swing"`` (:mod:`byogg.hand.forearm_plan`: the wrist angles
            with which the hand reaches the grasp once the user *swings* the forearm, without rolling it
            about its own axis, which a socket does not allow; of that one-parameter family over FE, the
            plan with the least ``swing + plan_roll_weight * roll``, where roll is the turn about the
            forearm that the rules below would still leave: PS beyond its limits, the right-hand fold of a
            positive PS, the always-pinch PS = 0).
        plan_fe_step_deg: FE grid step of the ``"forearm_swing"`` family, degrees.
        plan_roll_weight: weight of the roll left against the swing (a user swings easily and barely
            rolls).
        plan_max_swing_deg: with ``"forearm_swing"``, a grasp whose best plan needs more swing than this is
            not executable (:meth:`HannesHand.executable_mask`); the mapping still plans it.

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
        set_ = object.__setattr__  # frozen: normalise lists (from TOML/CLI) to tuples
        for name in (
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
        ):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
                raise ConfigError(f"hand.hannes.{name}: expected a finite number, got {v!r}")
            set_(self, name, float(v))
        for name in ("eul_e2c_deg", "t_e2c_m"):
            v = getattr(self, name)
            try:
                t = tuple(float(x) for x in v)
            except (TypeError, ValueError):
                raise ConfigError(f"hand.hannes.{name}: expected three numbers, got {v!r}") from None
            if len(t) != 3 or not all(math.isfinite(x) for x in t):
                raise ConfigError(f"hand.hannes.{name}: expected three finite numbers, got {v!r}")
            set_(self, name, t)
        set_(self, "wps_limits_deg", _pair(self.wps_limits_deg, "wps_limits_deg"))
        set_(self, "wfe_limits_deg", _pair(self.wfe_limits_deg, "wfe_limits_deg"))
        set_(self, "wps_cmd_limits", _pair(self.wps_cmd_limits, "wps_cmd_limits", as_int=True))
        set_(self, "wfe_cmd_limits", _pair(self.wfe_cmd_limits, "wfe_cmd_limits", as_int=True))
        set_(self, "fingers_cmd_limits", _pair(self.fingers_cmd_limits, "fingers_cmd_limits", as_int=True))
        set_(self, "fingers_map_width_m", _pair(self.fingers_map_width_m, "fingers_map_width_m"))
        set_(self, "fingers_map_cmd", _pair(self.fingers_map_cmd, "fingers_map_cmd", increasing=False))
        set_(self, "ik_gains_per_s", _pair(self.ik_gains_per_s, "ik_gains_per_s", increasing=False))

        if self.L2_m < 0 or self.L1_m < 0:
            raise ConfigError(f"hand.hannes.L1_m/L2_m: expected >= 0, got {self.L1_m}, {self.L2_m}")
        if self.fingers_map_width_m[0] < 0:
            raise ConfigError(
                f"hand.hannes.fingers_map_width_m: expected widths >= 0, got {self.fingers_map_width_m}"
            )
        if self.fingers_map_cmd[0] < self.fingers_map_cmd[1]:
            raise ConfigError(
                "hand.hannes.fingers_map_cmd: expected (cmd at narrowest, cmd at widest) non-increasing "
                f"(open = {self.fingers_cmd_limits[0]} is the low end), got {self.fingers_map_cmd}"
            )
        if self.narrow_grasp_width_m < 0:
            raise ConfigError(
                f"hand.hannes.narrow_grasp_width_m: expected >= 0, got {self.narrow_grasp_width_m}"
            )
        if self.executable_wps_tol_deg < 0:
            raise ConfigError(
                f"hand.hannes.executable_wps_tol_deg: expected >= 0, got {self.executable_wps_tol_deg}"
            )
        for name in (
            "narrow_grasp_zero_wps",
            "right_hand_fold_wps",
            "try_flipped_alternative",
            "executable_within_limits",
        ):
            if not isinstance(getattr(self, name), bool):
                raise ConfigError(f"hand.hannes.{name}: expected a bool, got {getattr(self, name)!r}")
        if self.wrist_plan not in WRIST_PLANS:
            raise ConfigError(
                f"hand.hannes.wrist_plan: expected one of {WRIST_PLANS}, got {self.wrist_plan!r}"
            )
        if not 0.01 <= self.plan_fe_step_deg <= 10.0:
            raise ConfigError(
                f"hand.hannes.plan_fe_step_deg: expected in [0.01, 10] deg, got {self.plan_fe_step_deg}"
            )
        if self.plan_fe_weight < 0:
            raise ConfigError(f"hand.hannes.plan_fe_weight: expected >= 0, got {self.plan_fe_weight}")
        if self.plan_roll_weight < 0 or not 0 < self.plan_max_swing_deg <= 180:
            raise ConfigError(
                "hand.hannes.plan_roll_weight/plan_max_swing_deg: expected >= 0 and in (0, 180], got "
                f"{self.plan_roll_weight}, {self.plan_max_swing_deg}"
            )
        if self.alternative_rule not in ALTERNATIVE_RULES:
            raise ConfigError(
                f"hand.hannes.alternative_rule: expected one of {ALTERNATIVE_RULES}, got {self.alternative_rule!r}"
            )
        if self.command_rounding not in ROUNDING_RULES:
            raise ConfigError(
                f"hand.hannes.command_rounding: expected one of {ROUNDING_RULES}, got {self.command_rounding!r}"
            )
        if self.ik_stop_rule not in STOP_RULES:
            raise ConfigError(
                f"hand.hannes.ik_stop_rule: expected one of {STOP_RULES}, got {self.ik_stop_rule!r}"
            )
        if not all(g > 0 for g in self.ik_gains_per_s):
            raise ConfigError(f"hand.hannes.ik_gains_per_s: expected values > 0, got {self.ik_gains_per_s}")
        if self.ik_dt_s <= 0 or self.ik_tol_rad <= 0:
            raise ConfigError(
                f"hand.hannes.ik_dt_s/ik_tol_rad: expected > 0, got {self.ik_dt_s}, {self.ik_tol_rad}"
            )
        if (
            isinstance(self.ik_max_steps, bool)
            or int(self.ik_max_steps) != self.ik_max_steps
            or self.ik_max_steps < 1
        ):
            raise ConfigError(
                f"hand.hannes.ik_max_steps: expected an integer >= 1, got {self.ik_max_steps!r}"
            )
        set_(self, "ik_max_steps", int(self.ik_max_steps))
        for name, lim in (
            ("home_wps_cmd", self.wps_cmd_limits),
            ("home_wfe_cmd", self.wfe_cmd_limits),
            ("home_fingers_cmd", self.fingers_cmd_limits),
        ):
            v = getattr(self, name)
            if isinstance(v, bool) or int(v) != v or not lim[0] <= v <= lim[1]:
                raise ConfigError(f"hand.hannes.{name}: expected an integer in {list(lim)}, got {v!r}")
            set_(self, name, int(v))
        for name, lim in (("home_wps_deg", self.wps_limits_deg), ("home_wfe_deg", self.wfe_limits_deg)):
            if not lim[0] <= getattr(self, name) <= lim[1]:
                raise ConfigError(
                    f"hand.hannes.{name}: expected in {list(lim)} deg, got {getattr(self, name)}"
                )
        if not 0 < self.pose_rotation_tol < 1:
            raise ConfigError(
                f"hand.hannes.pose_rotation_tol: expected in (0, 1), got {self.pose_rotation_tol}"
            )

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


@dataclass(frozen=True, slots=True)
class HannesLimits:
    """Every limit a command is clamped to (all inclusive).

    Attributes:
        wps_deg, wfe_deg: joint limits, degrees.
        wps_cmd, wfe_cmd: command ranges, integers.
        fingers_cmd: (open, closed) finger command, integers.
        fingers: (0.0, 1.0): closure fraction, 0 = open.
    """

    wps_deg: tuple[float, float]
    wfe_deg: tuple[float, float]
    wps_cmd: tuple[int, int]
    wfe_cmd: tuple[int, int]
    fingers_cmd: tuple[int, int]
    fingers: tuple[float, float] = (0.0, 1.0)

    def contains(self, cmd: HandCommand) -> bool:
        """Whether every field of ``cmd`` is finite and inside these limits."""
        vals = (cmd.wps_deg, cmd.wfe_deg, cmd.fingers)
        if not all(math.isfinite(float(v)) for v in vals):
            return False
        ints = (cmd.wps_cmd, cmd.wfe_cmd, cmd.fingers_cmd)
        if not all(isinstance(v, int) and not isinstance(v, bool) for v in ints):
            return False
        return (
            self.wps_deg[0] <= cmd.wps_deg <= self.wps_deg[1]
            and self.wfe_deg[0] <= cmd.wfe_deg <= self.wfe_deg[1]
            and self.wps_cmd[0] <= cmd.wps_cmd <= self.wps_cmd[1]
            and self.wfe_cmd[0] <= cmd.wfe_cmd <= self.wfe_cmd[1]
            and self.fingers_cmd[0] <= cmd.fingers_cmd <= self.fingers_cmd[1]
            and 0.0 <= cmd.fingers <= 1.0
        )


class HannesKinematics:
    """Product-of-exponentials model of the Hannes 2R wrist with the palm camera.

    Joint vector ``q_rad = (q_ps, q_fe)`` (2,), radians. See the module docstring for axes,
    frames and Jacobian conventions.

    Example:
        >>> kin = HannesKinematics()
        >>> np.round(kin.fk(np.zeros(2))[:3, 3], 3)  # hand 80 mm along the forearm
        array([0.  , 0.08, 0.  ])
    """

    n_joints = 2

    def __init__(self, config: HannesConfig | None = None) -> None:
        cfg = config or HannesConfig()
        self.config = cfg
        self._omega = np.array([[0.0, 1.0, 0.0], [0.0, 0.0, -1.0]])  # unit joint axes, base frame, home
        self._point = np.array([[0.0, 0.0, 0.0], [0.0, cfg.L1_m, 0.0]])  # a point on each axis
        self._W = [hat(w) for w in self._omega]
        self._WW = [W @ W for W in self._W]
        self.screws_base = np.array(
            [np.concatenate([-np.cross(w, p), w]) for w, p in zip(self._omega, self._point, strict=True)]
        )  # (2, 6) space screw axes (v, omega)
        self.M0_base_ee = np.eye(4)
        self.M0_base_ee[1, 3] = cfg.L1_m + cfg.L2_m
        self.T_ee_cam = np.eye(4)
        self.T_ee_cam[:3, :3] = rotation_from_intrinsic_euler_zyx_deg(*cfg.eul_e2c_deg)
        self.T_ee_cam[:3, 3] = cfg.t_e2c_m
        self.R_ee_cam = self.T_ee_cam[:3, :3].copy()
        self._R_M0_cam = self.M0_base_ee[:3, :3] @ self.R_ee_cam
        self.T_cam_ee = np.eye(4)
        self.T_cam_ee[:3, :3] = self.R_ee_cam.T
        self.T_cam_ee[:3, 3] = -self.R_ee_cam.T @ self.T_ee_cam[:3, 3]
        self.Ad_cam_ee = adjoint(self.T_cam_ee)
        self.q_limits_rad = np.radians(np.array([cfg.wps_limits_deg, cfg.wfe_limits_deg], dtype=np.float64))
        self.q_limits_rad.flags.writeable = False

    # ------------------------------------------------------------------ helpers
    @staticmethod
    def _q(q_rad: ArrayLike) -> F64:
        q = np.asarray(q_rad, dtype=np.float64)
        if q.shape != (2,):
            raise ShapeError(f"q_rad: expected shape (2,), got {q.shape}", expected=(2,), actual=q.shape)
        return q

    def _rot(self, i: int, angle_rad: float) -> F64:
        return _I3 + math.sin(angle_rad) * self._W[i] + (1.0 - math.cos(angle_rad)) * self._WW[i]

    def _exp(self, i: int, angle_rad: float) -> F64:
        """exp([S_i] theta) of revolute joint i: rotation about the axis through ``_point[i]``."""
        T = np.eye(4)
        R = self._rot(i, angle_rad)
        T[:3, :3] = R
        T[:3, 3] = (np.eye(3) - R) @ self._point[i]
        return T

    # --------------------------------------------------------------- kinematics
    def fk(self, q_rad: ArrayLike) -> F64:
        """Hand pose ``T_base_ee`` (4, 4) at ``q_rad`` (2,) = (q_ps, q_fe), radians."""
        q = self._q(q_rad)
        return self._exp(0, q[0]) @ self._exp(1, q[1]) @ self.M0_base_ee

    def T_base_cam(self, q_rad: ArrayLike) -> F64:
        """Camera pose ``T_base_cam = T_base_ee @ T_ee_cam`` (4, 4) at ``q_rad`` (2,)."""
        return self.fk(q_rad) @ self.T_ee_cam

    def rotation_base_cam(self, q_rad: F64) -> F64:
        """Camera rotation ``R_base_cam`` (3, 3) at ``q_rad`` (2,) (fast path of :meth:`T_base_cam`)."""
        return self._rot(0, q_rad[0]) @ self._rot(1, q_rad[1]) @ self._R_M0_cam

    def jacobian_base(self, q_rad: ArrayLike) -> F64:
        """Space Jacobian ``J_base`` (6, 2): twist ``(v, omega)`` of ``T_dot T^-1`` in base coordinates."""
        q = self._q(q_rad)
        J = np.empty((6, 2))
        J[:, 0] = self.screws_base[0]
        J[:, 1] = adjoint(self._exp(0, q[0])) @ self.screws_base[1]
        return J

    def jacobian_ee(self, q_rad: ArrayLike) -> F64:
        """Body Jacobian ``J_ee`` (6, 2): twist ``(v, omega)`` of ``T^-1 T_dot`` in the hand frame."""
        q = self._q(q_rad)
        T = self.fk(q)
        T_inv = np.eye(4)
        T_inv[:3, :3] = T[:3, :3].T
        T_inv[:3, 3] = -T[:3, :3].T @ T[:3, 3]
        return adjoint(T_inv) @ self.jacobian_base(q)

    def jacobian_cam(self, q_rad: ArrayLike) -> F64:
        """Camera-frame Jacobian ``J_cam = Ad(T_cam_ee) @ J_ee`` (6, 2): body twist of the camera frame."""
        return self.Ad_cam_ee @ self.jacobian_ee(q_rad)

    def jacobian_cam_angular(self, q_rad: F64) -> F64:
        """Angular rows (3, 2) of :meth:`jacobian_cam` (fast path): ``omega_cam = J @ qdot``."""
        # R_base_cam^T [w1, R1(q1) w2] = R_M0cam^T [R2(q2)^T w1, w2]: R1 fixes w1, and R2 fixes w2.
        J = np.empty((3, 2))
        J[:, 0] = self._rot(1, q_rad[1]).T @ self._omega[0]
        J[:, 1] = self._omega[1]
        return self._R_M0_cam.T @ J


@dataclass(frozen=True, slots=True, kw_only=True)
class HannesMapping:
    """Everything :meth:`HannesHand.solve` decided, for inspection and tests.

    Attributes:
        command: the clamped hand command (what :meth:`HannesHand.map_grasp` returns).
        valid_input: False when the input was unusable (non-finite, degenerate) and ``command`` is home.
        reason: why the input was rejected ("" when valid).
        q_start_rad: (2,) IK start configuration, radians (inside the limits).
        R_cam_target: (3, 3) chosen desired camera rotation in the *current* camera frame
            (identity when the input was invalid).
        flipped: True when the 180-degree alternative about the optical axis was chosen.
        alternative_costs: (cost of the original, cost of the flipped) under ``alternative_rule``
            (``inf`` for a candidate not considered).
        ik: the IK result of the chosen alternative (None when the input was invalid).
        forearm_swing_rad: with ``wrist_plan = "forearm_swing"``, the swing of the forearm the plan needs
            (nan with the camera plan).
    """

    command: HandCommand
    valid_input: bool
    reason: str
    q_start_rad: F64
    R_cam_target: F64
    flipped: bool = False
    alternative_costs: tuple[float, float] = (math.inf, math.inf)
    ik: OrientationIKResult | None = None
    forearm_swing_rad: float = math.nan


_RZ_PI = np.diag([-1.0, -1.0, 1.0])


class HannesHand:
    """Hannes hand model: home pose, grasp -> pre-shape mapping, command limits.

    Implements :class:`byogg.hand.base.HandModel`. Every :class:`HandCommand` this class builds goes
    through :meth:`clamp_command`, so all outputs are finite and inside :attr:`limits` whatever the input.
    """

    def __init__(self, config: HannesConfig | None = None) -> None:
        self.config = config or HannesConfig()
        self.kinematics = HannesKinematics(self.config)
        c = self.config
        self.limits = HannesLimits(
            wps_deg=c.wps_limits_deg,
            wfe_deg=c.wfe_limits_deg,
            wps_cmd=c.wps_cmd_limits,
            wfe_cmd=c.wfe_cmd_limits,
            fingers_cmd=c.fingers_cmd_limits,
        )
        self._ik_cfg = c.ik_config()
        self._R_corr = rot_z(math.radians(c.grasp_correction_rz_deg)) @ rot_y(
            math.radians(c.grasp_correction_ry_deg)
        )
        self.q_home_rad = np.radians(np.array([c.home_wps_deg, c.home_wfe_deg]))
        self.q_home_rad.flags.writeable = False

    # ------------------------------------------------------------ conversions
    @staticmethod
    def _lin(x: float, src: tuple[float, float], dst: tuple[float, float]) -> float:
        return dst[0] + (x - src[0]) * (dst[1] - dst[0]) / (src[1] - src[0])

    def _to_int_cmd(self, x: object, lim: tuple[int, int], home: int) -> int:
        try:
            v = float(x)  # type: ignore[arg-type]
        except (TypeError, ValueError):
            return home
        if not math.isfinite(v):
            return home
        v = min(max(v, float(lim[0])), float(lim[1]))
        i = math.floor(v + 0.5) if self.config.command_rounding == "nearest" else int(v)
        return int(min(max(i, lim[0]), lim[1]))

    @staticmethod
    def _finite_or_none(x: object) -> float | None:
        if x is None:
            return None
        try:
            v = float(x)  # type: ignore[arg-type]
        except (TypeError, ValueError):
            return None
        return v if math.isfinite(v) else None

    def angles_from_command(self, wps_cmd: float, wfe_cmd: float) -> tuple[float, float]:
        """Model angles (wps_deg, wfe_deg) of a command by the inverse linear maps (inputs clamped first)."""
        c = self.config
        w = min(max(float(wps_cmd), c.wps_cmd_limits[0]), c.wps_cmd_limits[1])
        f = min(max(float(wfe_cmd), c.wfe_cmd_limits[0]), c.wfe_cmd_limits[1])
        return self._lin(w, c.wps_cmd_limits, c.wps_limits_deg), self._lin(
            f, c.wfe_cmd_limits, c.wfe_limits_deg
        )

    def fingers_cmd_from_width(self, width_m: float) -> float:
        """Finger command (float, already inside ``fingers_cmd_limits``) for a grasp width in metres.

        The width is clamped into ``fingers_map_width_m``, mapped linearly onto ``fingers_map_cmd`` and
        the result clamped into the finger limits. Non-finite widths give the open command.

        Example:
            >>> hand = HannesHand()
            >>> hand.fingers_cmd_from_width(0.08), hand.fingers_cmd_from_width(0.0)
            (25.0, 70.0)
        """
        c = self.config
        open_cmd, closed_cmd = c.fingers_cmd_limits
        try:
            w = float(width_m)
        except (TypeError, ValueError):
            return float(open_cmd)
        if not math.isfinite(w):
            return float(open_cmd)
        w = min(max(w, c.fingers_map_width_m[0]), c.fingers_map_width_m[1])
        f = self._lin(w, c.fingers_map_width_m, c.fingers_map_cmd)
        return float(min(max(f, open_cmd), closed_cmd))

    def clamp_command(
        self,
        wps_cmd: float,
        wfe_cmd: float,
        fingers_cmd: float,
        *,
        wps_deg: float | None = None,
        wfe_deg: float | None = None,
        ik: OrientationIKResult | None = None,
    ) -> HandCommand:
        """THE limit-enforcing function: every command of this class is built here.

        Command values are clamped into their ranges and rounded to integers (non-finite or non-numeric
        values are replaced by the home command of that channel). Angles, when given and finite, are
        clamped into the joint limits; otherwise they are the inverse linear map of the integer command.

        Args:
            wps_cmd, wfe_cmd, fingers_cmd: requested commands (any float; rounded per ``command_rounding``).
            wps_deg, wfe_deg: the model angles these commands stand for, degrees (optional).
            ik: the IK result to attach.

        Returns:
            A command inside :attr:`limits` (checked by :meth:`HannesLimits.contains`).
        """
        c = self.config
        wps_i = self._to_int_cmd(wps_cmd, c.wps_cmd_limits, c.home_wps_cmd)
        wfe_i = self._to_int_cmd(wfe_cmd, c.wfe_cmd_limits, c.home_wfe_cmd)
        fing_i = self._to_int_cmd(fingers_cmd, c.fingers_cmd_limits, c.home_fingers_cmd)
        wps_from_cmd, wfe_from_cmd = self.angles_from_command(wps_i, wfe_i)
        a = self._finite_or_none(wps_deg)
        b = self._finite_or_none(wfe_deg)
        wps_out = wps_from_cmd if a is None else min(max(a, c.wps_limits_deg[0]), c.wps_limits_deg[1])
        wfe_out = wfe_from_cmd if b is None else min(max(b, c.wfe_limits_deg[0]), c.wfe_limits_deg[1])
        lo, hi = c.fingers_cmd_limits
        fingers = min(max((fing_i - lo) / (hi - lo), 0.0), 1.0)
        return HandCommand(
            wps_deg=float(wps_out),
            wfe_deg=float(wfe_out),
            fingers=float(fingers),
            wps_cmd=wps_i,
            wfe_cmd=wfe_i,
            fingers_cmd=fing_i,
            ik=ik,
        )

    def command_from_angles(
        self, wps_deg: float, wfe_deg: float, fingers: float, *, ik: OrientationIKResult | None = None
    ) -> HandCommand:
        """Command for model angles (degrees) and a finger closure fraction (0 open .. 1 closed).

        No mapping rules (narrow grasp, right-hand fold) are applied here; values are clamped.
        Non-finite angles give the home command of that joint; a non-finite closure gives open.
        """
        c = self.config
        a = self._finite_or_none(wps_deg)
        b = self._finite_or_none(wfe_deg)
        if a is not None:
            a = min(max(a, c.wps_limits_deg[0]), c.wps_limits_deg[1])
        if b is not None:
            b = min(max(b, c.wfe_limits_deg[0]), c.wfe_limits_deg[1])
        f = self._finite_or_none(fingers)
        lo, hi = c.fingers_cmd_limits
        f_cmd = float(lo) if f is None else lo + min(max(f, 0.0), 1.0) * (hi - lo)
        return self.clamp_command(
            math.nan if a is None else self._lin(a, c.wps_limits_deg, c.wps_cmd_limits),
            math.nan if b is None else self._lin(b, c.wfe_limits_deg, c.wfe_cmd_limits),
            f_cmd,
            wps_deg=a,
            wfe_deg=b,
            ik=ik,
        )

    # ------------------------------------------------------------------ public
    def home(self) -> HandCommand:
        """Home command (authors: PS 0, FE 50, fingers 0 = open) with the model home angles."""
        c = self.config
        return self.clamp_command(
            c.home_wps_cmd, c.home_wfe_cmd, c.home_fingers_cmd, wps_deg=c.home_wps_deg, wfe_deg=c.home_wfe_deg
        )

    def map_grasp(
        self, grasp: Grasp, T_world_cam: NDArray[np.float64], q_current_rad: ArrayLike | None = None
    ) -> HandCommand:
        """Pre-shape for ``grasp`` (world = F0 frame) seen from the camera pose ``T_world_cam``.

        Args:
            grasp: the candidate, in the world (F0 camera) frame; only its approach, baseline and width
                are used (the wrist is orientation-only).
            T_world_cam: (4, 4) current camera pose, camera-to-world.
            q_current_rad: (2,) current wrist configuration (PS, FE), radians, i.e. the configuration at
                which ``T_world_cam`` was observed; default the model home angles.

        Returns:
            A command inside :attr:`limits`; the home command when the input is unusable.

        Raises:
            ShapeError: ``T_world_cam`` is not (4, 4), or a grasp vector is not (3,).
        """
        return self.solve(grasp, T_world_cam, q_current_rad).command

    def solve(
        self, grasp: Grasp, T_world_cam: NDArray[np.float64], q_current_rad: ArrayLike | None = None
    ) -> HannesMapping:
        """:meth:`map_grasp` with every intermediate decision (see :class:`HannesMapping`)."""
        c = self.config
        q_start = self._start_configuration(q_current_rad)
        T = np.asarray(T_world_cam, dtype=np.float64)
        if T.shape != (4, 4):
            raise ShapeError(
                f"T_world_cam: expected shape (4, 4), got {T.shape}", expected=(4, 4), actual=T.shape
            )
        a = np.asarray(grasp.approach, dtype=np.float64)
        b = np.asarray(grasp.baseline, dtype=np.float64)
        for name, v in (("approach", a), ("baseline", b)):
            if v.shape != (3,):
                raise ShapeError(
                    f"grasp.{name}: expected shape (3,), got {v.shape}", expected=(3,), actual=v.shape
                )

        R_wc, why = self._camera_rotation(T)
        R_wg = None
        if R_wc is not None:
            R_wg, why = self._grasp_rotation(a, b)
        width = self._finite_or_none(grasp.width_m)
        if R_wg is not None and width is None:
            why = "width_m is not finite"
        if R_wc is None or R_wg is None or width is None:
            log.warning("hannes: invalid grasp mapping input (%s); returning the home command", why)
            ik = OrientationIKResult(
                q_rad=q_start.copy(),
                success=False,
                iterations=0,
                residual=math.inf,
                reason=f"invalid_input: {why}",
                rotation_error_rad=math.inf,
            )
            home = self.home()
            cmd = self.clamp_command(
                home.wps_cmd,
                home.wfe_cmd,
                home.fingers_cmd,
                wps_deg=home.wps_deg,
                wfe_deg=home.wfe_deg,
                ik=ik,
            )
            return HannesMapping(
                command=cmd, valid_input=False, reason=why, q_start_rad=q_start, R_cam_target=np.eye(3)
            )

        if c.wrist_plan == "forearm_swing":
            return self._solve_forearm_swing(R_wc, R_wg, width, q_start)
        R_cam_des = R_wc.T @ R_wg @ self._R_corr
        candidates = [R_cam_des, R_cam_des @ _RZ_PI] if c.try_flipped_alternative else [R_cam_des]
        R_base_cam0 = self.kinematics.rotation_base_cam(q_start)
        costs = [math.inf, math.inf]
        results: list[OrientationIKResult | None] = [None, None]
        if c.alternative_rule == "ik":
            solved = [
                solve_orientation(self.kinematics, R_base_cam0 @ R, q_start, self._ik_cfg) for R in candidates
            ]
            for i, r in enumerate(solved):
                results[i] = r
                costs[i] = r.residual
            # converged first, then the lower residual, then the smaller joint motion
            chosen = min(
                range(len(solved)),
                key=lambda i: (
                    not solved[i].success,
                    solved[i].residual,
                    float(np.linalg.norm(solved[i].q_rad - q_start)),
                ),
            )
        else:
            for i, R in enumerate(candidates):
                w = so3_log(R)
                if c.alternative_rule == "axis_x":
                    costs[i] = abs(float(w[0]))
                elif c.alternative_rule == "xz_norm":
                    costs[i] = float(math.hypot(w[0], w[2]))
                else:
                    costs[i] = float(np.linalg.norm(w))
            chosen = 1 if costs[1] < costs[0] else 0
            results[chosen] = solve_orientation(
                self.kinematics, R_base_cam0 @ candidates[chosen], q_start, self._ik_cfg
            )
        ik = results[chosen]
        assert ik is not None

        ps_deg, fe_deg = (float(v) for v in np.degrees(ik.q_rad))
        cmd = self._pre_shape(ps_deg, fe_deg, width, ik)
        return HannesMapping(
            command=cmd,
            valid_input=True,
            reason="",
            q_start_rad=q_start,
            R_cam_target=candidates[chosen],
            flipped=chosen == 1,
            alternative_costs=(costs[0], costs[1]),
            ik=ik,
        )

    def wps_unfolded_deg(
        self, grasps: GraspSet, T_world_cam: NDArray[np.float64], q_current_rad: ArrayLike | None = None
    ) -> F64:
        """PS the IK of :meth:`solve` reaches for every grasp, before the mapping rules (closed form).

        Vectorised, for every approach frame. It makes the same choice as :meth:`solve` between the
        desired camera rotation and its flipped alternative (``alternative_rule`` ``"xz_norm"``,
        ``"axis_x"`` or ``"angle"`` evaluated exactly; ``"ik"`` approximated by "inside the limits, then
        the smaller joint motion"), then solves the converged state of the loop in closed form: the loop
        drives the camera x and z rotation errors to zero, so it ends with the camera y axis (the
        fingers' closing direction) on the target's y axis ``t`` (in the base frame); with
        ``R_base_cam(q) = Ry(q_ps) Rz(-q_fe) R_ee_cam``, FE is fixed by ``t_y`` and PS by ``(t_x, t_z)``.
        Angles are clipped to the joint limits like the loop's.

        Args:
            grasps: N candidates (a :class:`byogg.types.GraspSet`, world = F0 frame).
            T_world_cam: (4, 4) camera pose the mapping would use.
            q_current_rad: (2,) wrist configuration the IK starts from; default the model home angles.

        Returns:
            (N,) PS in degrees (nan for every grasp when ``T_world_cam`` is unusable: the mapping then
            returns home).
        """
        return self._closed_form(grasps, T_world_cam, q_current_rad)[0]

    def executable_mask(
        self, grasps: GraspSet, T_world_cam: NDArray[np.float64], q_current_rad: ArrayLike | None = None
    ) -> NDArray[np.bool_]:
        """Which grasps the hand executes as planned: (N,) bool.

        With the right-hand rule (``right_hand_fold_wps``) a grasp whose unfolded PS
        (:meth:`wps_unfolded_deg`) is above ``executable_wps_tol_deg`` is commanded at ``-PS``: the
        fingers close across a mirrored axis. Narrow grasps (the "always pinch" rule, PS forced to 0)
        are executable; with the rule off, or with an unusable camera pose, every grasp is. With
        ``executable_within_limits`` a grasp whose closed-form wrist angles lie beyond the joint limits
        is not executable either (whatever the rule).

        Cost: median 0.59 ms for 200 grasps on the 2-core CPU (vectorised, no IK loop;
        `benchmarks/bench_executable_mask.py`); the pipeline computes it once, on the trigger frame. With
        ``wrist_plan = "forearm_swing"`` it is :meth:`_forearm_executable` instead (4.2 ms for 200 grasps).
        """
        c = self.config
        n = len(grasps.widths_m)
        if c.wrist_plan == "forearm_swing":
            return self._forearm_executable(grasps, T_world_cam, q_current_rad)
        if (not c.right_hand_fold_wps and not c.executable_within_limits) or n == 0:
            return np.ones(n, dtype=bool)
        ps, inside = self._closed_form(grasps, T_world_cam, q_current_rad)
        ok = np.ones(n, dtype=bool)
        if c.right_hand_fold_wps:
            ok = ~(ps > c.executable_wps_tol_deg)  # nan (unusable pose) -> executable
            if c.narrow_grasp_zero_wps:
                ok |= np.asarray(grasps.widths_m, dtype=np.float64) < c.narrow_grasp_width_m
        if c.executable_within_limits:
            ok &= inside
        return ok

    def _closed_form(
        self, grasps: GraspSet, T_world_cam: NDArray[np.float64], q_current_rad: ArrayLike | None
    ) -> tuple[F64, NDArray[np.bool_]]:
        """(PS degrees clipped to the limits (N,), whether both closed-form angles are inside the limits (N,))."""
        a = np.asarray(grasps.approaches, dtype=np.float64).reshape(-1, 3)
        b = np.asarray(grasps.baselines, dtype=np.float64).reshape(-1, 3)
        n = len(a)
        R_wc, _ = self._camera_rotation(np.asarray(T_world_cam, dtype=np.float64))
        if n == 0 or R_wc is None:
            return np.full(n, np.nan), np.ones(n, dtype=bool)
        q_start = self._start_configuration(q_current_rad)
        q = self._closed_form_q(_grasp_rotations(a, b), R_wc, q_start)
        lo_q, hi_q = self.kinematics.q_limits_rad[:, 0], self.kinematics.q_limits_rad[:, 1]
        inside = np.all((q >= lo_q - 1e-9) & (q <= hi_q + 1e-9), axis=1)
        return np.degrees(np.clip(q[:, 0], lo_q[0], hi_q[0])), inside

    def _closed_form_q(self, R_wg: F64, R_wc: F64, q_start: F64) -> F64:
        """(N, 2) converged wrist angles of the camera plan for grasp rotations ``R_wg`` (N, 3, 3), radians
        (FE before clipping to its limits, PS not clipped; see :meth:`_ps_fe_for_camera_y`)."""
        c = self.config
        kin = self.kinematics
        n = len(R_wg)
        R_des = np.einsum("ji,njk->nik", R_wc, R_wg) @ self._R_corr  # R_wc^T R_wg R_corr
        flip = np.zeros(n, dtype=bool)
        lo_q, hi_q = kin.q_limits_rad[:, 0], kin.q_limits_rad[:, 1]
        R_b0 = kin.rotation_base_cam(q_start)
        t0 = R_des[:, :, 1] @ R_b0.T  # (N, 3): desired camera y in the base frame (flipped: -t0)
        if c.try_flipped_alternative:
            if c.alternative_rule == "ik":
                qa = self._ps_fe_for_camera_y(t0, q_start)
                qb = self._ps_fe_for_camera_y(-t0, q_start)

                def key(q: F64) -> tuple[F64, F64]:
                    out = np.any((q < lo_q - 1e-9) | (q > hi_q + 1e-9), axis=1)
                    return out, np.linalg.norm(np.clip(q, lo_q, hi_q) - q_start, axis=1)

                (oa, da), (ob, db) = key(qa), key(qb)
                flip = (ob < oa) | ((ob == oa) & (db < da))
            else:
                cost0 = self._alternative_cost(R_des)
                cost1 = self._alternative_cost(R_des @ _RZ_PI)
                flip = cost1 < cost0
        t = np.where(flip[:, None], -t0, t0)
        return self._ps_fe_for_camera_y(t, q_start)

    # ----------------------------------------------------------- forearm plan
    def _R_ee_grasp(self) -> F64:
        """(3, 3) the hand's grasp frame in the hand frame: the one the correction puts on the camera."""
        return self.kinematics.R_ee_cam @ self._R_corr.T

    def _ps_command_deg(self, ps_deg: F64, widths_m: F64) -> F64:
        """PS the mapping rules command for an unfolded PS (degrees, broadcasting): limits, pinch, fold."""
        c = self.config
        out = np.clip(ps_deg, *c.wps_limits_deg)
        if c.narrow_grasp_zero_wps:
            out = np.where(widths_m < c.narrow_grasp_width_m, 0.0, out)
        if c.right_hand_fold_wps:
            out = -np.abs(out)
        return out

    def _pre_shape(self, ps_deg: float, fe_deg: float, width: float, ik: OrientationIKResult) -> HandCommand:
        """The command of a solved wrist (PS before the rules): the rules, the maps, the limits."""
        c = self.config
        # + 0.0: no negative zero
        ps_cmd = float(self._ps_command_deg(np.array(ps_deg), np.array(width))) + 0.0
        return self.clamp_command(
            self._lin(ps_cmd, c.wps_limits_deg, c.wps_cmd_limits),
            self._lin(fe_deg, c.wfe_limits_deg, c.wfe_cmd_limits),
            self.fingers_cmd_from_width(width),
            wps_deg=ps_cmd,
            wfe_deg=fe_deg,
            ik=ik,
        )

    def _forearm_choice(
        self, R_wg: F64, R_wc: F64, q_start: F64, widths_m: F64
    ) -> tuple[F64, F64, F64, F64, NDArray[np.intp]]:
        """Best forearm-swing plan of each grasp -> (ps_deg, fe_deg, swing_rad, roll_rad, variant), each (N,).

        ``ps_deg`` is the plan's PS before the rules, ``roll_rad`` the turn about the forearm the rules
        leave (``|commanded PS - PS|``), ``variant`` 1 for the symmetric grasp. Ties go to the FE nearer
        the start configuration.
        """
        from byogg.hand.forearm_plan import forearm_plans

        c = self.config
        kin = self.kinematics
        lo, hi = (math.radians(v) for v in c.wfe_limits_deg)
        step = math.radians(c.plan_fe_step_deg)
        fe_grid = np.linspace(lo, hi, max(2, int(round((hi - lo) / step)) + 1))
        R_wf = R_wc @ kin.rotation_base_cam(q_start).T
        plans = forearm_plans(R_wg, R_wf, self._R_ee_grasp(), fe_grid)
        ps_deg = np.degrees(plans.ps_rad)
        w = np.asarray(widths_m, dtype=np.float64).reshape(-1, 1, 1)
        roll = np.radians(np.abs(self._ps_command_deg(ps_deg, w) - ps_deg))
        # the camera plan's FE (clipped): the plan stays near the forearm motion the authors' mapping asks for
        fe_ref = np.clip(self._closed_form_q(R_wg, R_wc, q_start)[:, 1], lo, hi).reshape(-1, 1, 1)
        cost = (
            plans.swing_rad
            + c.plan_roll_weight * roll
            + c.plan_fe_weight * np.abs(fe_grid - fe_ref)
            + 1e-6 * np.abs(fe_grid - q_start[1])
        )
        if not c.try_flipped_alternative:
            cost[:, 1] = np.inf
        n = len(R_wg)
        k = np.argmin(cost.reshape(n, -1), axis=1)
        v, f = np.unravel_index(k, cost.shape[1:])
        rows = np.arange(n)
        pick = lambda a: a[rows, v, f]  # noqa: E731
        return pick(ps_deg), np.degrees(fe_grid[f]), pick(plans.swing_rad), pick(roll), v

    def _solve_forearm_swing(self, R_wc: F64, R_wg: F64, width: float, q_start: F64) -> HannesMapping:
        """:meth:`solve` with ``wrist_plan = "forearm_swing"`` (valid input)."""
        ps, fe, swing, roll, v = self._forearm_choice(R_wg[None], R_wc, q_start, np.array([width]))
        ps_deg, fe_deg = float(ps[0]), float(fe[0])
        q = np.radians([ps_deg, fe_deg])
        R_target = R_wg @ _RZ_PI if v[0] == 1 else R_wg
        # what is left for the arm with the wrist at q and the forearm where it is now (swing, plus the roll)
        R_hand_now = (
            R_wc @ self.kinematics.rotation_base_cam(q_start).T @ self.kinematics.rotation_base_cam(q)
        )
        R_left = (R_hand_now @ self._R_corr.T).T @ R_target  # hand grasp frame = camera R_corr^T
        ik = OrientationIKResult(
            q_rad=q,
            success=True,
            iterations=0,
            residual=float(roll[0]),
            reason=f"forearm_swing plan: swing {math.degrees(float(swing[0])):.1f} deg",
            rotation_error_rad=float(np.linalg.norm(so3_log(R_left))),
        )
        cmd = self._pre_shape(ps_deg, fe_deg, width, ik)
        return HannesMapping(
            command=cmd,
            valid_input=True,
            reason="",
            q_start_rad=q_start,
            R_cam_target=R_wc.T @ R_target @ self._R_corr,
            flipped=bool(v[0] == 1),
            ik=ik,
            forearm_swing_rad=float(swing[0]),
        )

    def _forearm_executable(
        self, grasps: GraspSet, T_world_cam: NDArray[np.float64], q_current_rad: ArrayLike | None
    ) -> NDArray[np.bool_]:
        """:meth:`executable_mask` with ``wrist_plan = "forearm_swing"``: the best plan leaves at most
        twice ``executable_wps_tol_deg`` of roll (the fold's error of a PS at the tolerance) and needs at
        most ``plan_max_swing_deg`` of swing."""
        c = self.config
        a = np.asarray(grasps.approaches, dtype=np.float64).reshape(-1, 3)
        n = len(a)
        R_wc, _ = self._camera_rotation(np.asarray(T_world_cam, dtype=np.float64))
        if n == 0 or R_wc is None:
            return np.ones(n, dtype=bool)
        R_wg = _grasp_rotations(a, np.asarray(grasps.baselines, dtype=np.float64).reshape(-1, 3))
        q_start = self._start_configuration(q_current_rad)
        _, _, swing, roll, _ = self._forearm_choice(
            R_wg, R_wc, q_start, np.asarray(grasps.widths_m, dtype=np.float64)
        )
        return (roll <= math.radians(2.0 * c.executable_wps_tol_deg) + 1e-9) & (
            swing <= math.radians(c.plan_max_swing_deg)
        )

    def _alternative_cost(self, R: F64) -> F64:
        """``alternative_rule`` cost (N,) of rotations (N, 3, 3): the magnitudes of their axis-angle
        (batched ``so3_log``, by scipy's rotation vectors, as :meth:`solve` costs one rotation)."""
        from scipy.spatial.transform import Rotation

        w = Rotation.from_matrix(R).as_rotvec()
        rule = self.config.alternative_rule
        if rule == "axis_x":
            return np.abs(w[:, 0])
        if rule == "xz_norm":
            return np.hypot(w[:, 0], w[:, 2])
        return np.linalg.norm(w, axis=1)

    def _ps_fe_for_camera_y(self, t: F64, q_start: F64) -> F64:
        """(N, 2) wrist angles (radians) putting the camera y axis on ``t`` (N, 3).

        ``Ry(ps) Rz(-fe) y_e = t`` with ``y_e`` the camera y axis in the hand frame: FE from the y
        component (of the two roots the one inside the FE limits, else the nearer one, ties to the one
        nearer the start), then PS as the turn about the forearm taking the xz part onto ``t``'s, at FE
        clipped to its limits. The FE returned is the root before clipping (outside the limits when
        ``t`` is out of reach); PS is not clipped.
        """
        kin = self.kinematics
        p, q, r = kin.R_ee_cam[:, 1]
        lo, hi = kin.q_limits_rad[1]
        rho = math.hypot(p, q)
        psi = math.atan2(q, p)
        # Rz(al) y_e has y component p sin(al) + q cos(al) = rho sin(al + psi)
        s = np.arcsin(np.clip(t[:, 1] / max(rho, 1e-12), -1.0, 1.0))
        fe = np.stack([psi - s, psi - (np.pi - s)], axis=1)  # fe = -al
        fe = (fe + np.pi) % (2.0 * np.pi) - np.pi
        fe_c = np.clip(fe, lo, hi)
        key = np.abs(fe - fe_c) * 1e3 + np.abs(fe_c - q_start[1])
        k = np.argmin(key, axis=1)
        rows = np.arange(len(t))
        fe_sel = fe_c[rows, k]
        al = -fe_sel
        ux = p * np.cos(al) - q * np.sin(al)
        uz = np.full_like(ux, r)
        # Ry(ps) (ux, ., uz) = (ux cos + uz sin, ., -ux sin + uz cos) = (t_x, ., t_z)
        ps = np.arctan2(uz * t[:, 0] - ux * t[:, 2], ux * t[:, 0] + uz * t[:, 2])
        return np.stack([ps, fe[rows, k]], axis=1)

    # ----------------------------------------------------------------- private
    def _start_configuration(self, q_current_rad: ArrayLike | None) -> F64:
        if q_current_rad is None:
            return np.array(self.q_home_rad)
        q = np.asarray(q_current_rad, dtype=np.float64)
        if q.shape != (2,):
            raise ShapeError(
                f"q_current_rad: expected shape (2,), got {q.shape}", expected=(2,), actual=q.shape
            )
        if not np.all(np.isfinite(q)):
            log.warning("hannes: non-finite q_current_rad %s; starting the IK from home", q)
            return np.array(self.q_home_rad)
        lim = self.kinematics.q_limits_rad
        return np.clip(q, lim[:, 0], lim[:, 1])

    def _camera_rotation(self, T: F64) -> tuple[F64 | None, str]:
        if not np.all(np.isfinite(T)):
            return None, "T_world_cam is not finite"
        R = T[:3, :3]
        if float(np.max(np.abs(R))) > 1.0 + self.config.pose_rotation_tol:
            return None, "T_world_cam rotation has entries beyond 1: not a rotation"
        try:
            U, s, Vt = np.linalg.svd(R)
        except np.linalg.LinAlgError:
            return None, "T_world_cam rotation: SVD failed"
        if float(np.max(np.abs(s - 1.0))) > self.config.pose_rotation_tol or np.linalg.det(U @ Vt) < 0:
            return None, f"T_world_cam rotation is not a rotation (singular values {np.round(s, 4).tolist()})"
        return U @ Vt, ""

    @staticmethod
    def _grasp_rotation(a: F64, b: F64) -> tuple[F64 | None, str]:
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


def _grasp_rotations(a: F64, b: F64) -> F64:
    """(N, 3, 3) grasp rotations ``[b_perp, a x b_perp, a]`` (columns) of approaches and baselines (N, 3)."""
    a = a / np.linalg.norm(a, axis=1, keepdims=True)
    b = b - np.einsum("ij,ij->i", a, b)[:, None] * a
    b = b / np.maximum(np.linalg.norm(b, axis=1, keepdims=True), 1e-12)
    return np.stack([b, np.cross(a, b), a], axis=2)


@HAND.register(
    "hannes",
    config=HannesConfig,
    summary="IIT Hannes: 2R wrist (PS, FE) + fingers; grasp -> pre-shape by the paper's Jacobian loop",
)
def _make_hannes(cfg: HannesConfig) -> HannesHand:
    return HannesHand(cfg)
