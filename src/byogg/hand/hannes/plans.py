"""The Hannes wrist plans: from a grasp and the camera pose to the wrist angles (PS, FE).

Camera plan (``wrist_plan = "camera"``, the paper's mapping, :class:`CameraPlan`): the desired camera
rotation in the current camera frame is ``R_cam_des = R_wc^T R_world_grasp Rz(-90) Ry(-45)`` (``R_wc``
the rotation of ``T_world_cam``; the authors' no-encoder path uses ``R_cw`` there, a mistake), optionally
flipped 180 deg about the desired optical axis, and :func:`byogg.hand.ik.solve_orientation` solves it from
the current wrist configuration. Only the camera x and z rotation errors are controllable with two joints,
so the loop places the camera y axis (the fingers' closing direction) along the grasp baseline; the
rotation about that axis is left for the user's arm (reported as ``rotation_error_rad``).
:meth:`CameraPlan.closed_form_q` gives the loop's converged state in closed form, for every grasp at once.

Forearm-swing plan (``wrist_plan = "forearm_swing"``, beyond the paper, :class:`ForearmSwingPlan`): a user
in a socket cannot pronate or supinate: the forearm *swings* (elbow, shoulder: any rotation about an axis
across its long axis) and barely *rolls* about that axis. Whenever the closing axis is not perpendicular
to the forearm, the rotation the camera plan leaves has a roll part that the user cannot make. This plan
is for the forearm pose *at the grasp*: the hand reaches the grasp orientation when the user swings the
forearm by some ``S`` (axis perpendicular to the forearm) and the wrist is at ``(ps, fe)``::

    R_world_forearm  exp(swing)  Ry(ps) Rz(-fe)  R_ee_grasp  =  R_world_grasp        (forearm frame: y along it)

For every FE this has exactly one solution (the swing-twist decomposition of
``N(fe) = R_world_forearm^T R_world_grasp R_ee_grasp^T Rz(fe)`` about the forearm axis ``y``: the twist is
PS, the rest is the swing), so the plans are a one-parameter family over the FE range, times the two
symmetric grasps (closing axis reversed). :func:`forearm_plans` evaluates the family on an FE grid in
closed form with quaternions (no iteration); the plan kept is the one of least
:func:`~byogg.hand.hannes.rules.forearm_plan_cost` (the swing plus a penalty on the roll that the mapping
rules leave).

Conventions as :mod:`byogg.hand.hannes.kinematics`: ``R_a_b`` maps b- to a-coordinates, radians inside.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple, Protocol

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.spatial.transform import Rotation

from byogg.errors import ShapeError
from byogg.geometry.se3 import rot_y, rot_z, so3_log
from byogg.hand.hannes import rules
from byogg.hand.hannes.config import HannesConfig
from byogg.hand.hannes.frames import camera_rotation, grasp_rotations
from byogg.hand.hannes.kinematics import HannesKinematics
from byogg.hand.ik import OrientationIKResult, solve_orientation
from byogg.types import GraspSet, HandCommand

__all__ = [
    "CameraPlan",
    "ForearmChoice",
    "ForearmPlans",
    "ForearmSwingPlan",
    "HannesMapping",
    "WristPlan",
    "forearm_plans",
    "grasp_correction",
]

F64 = NDArray[np.float64]
RZ_PI = np.diag([-1.0, -1.0, 1.0])  # Rz(180 deg): the symmetric grasp (closing axis, binormal reversed)
RZ_PI.flags.writeable = False


@dataclass(frozen=True, slots=True, kw_only=True)
class HannesMapping:
    """Everything :meth:`HannesHand.solve` decided, for inspection and tests (a :class:`~byogg.hand.base.HandPlan`).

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


class WristPlan(Protocol):
    """A wrist plan of the Hannes hand (``HannesConfig.wrist_plan``)."""

    def solve(self, R_wc: F64, R_wg: F64, width_m: float, q_start: F64) -> HannesMapping:
        """The mapping of one valid grasp: camera rotation ``R_wc`` (3, 3), grasp frame ``R_wg`` (3, 3)
        (world), its width (metres), the wrist's start ``q_start`` (2,) radians."""
        ...

    def executable_mask(
        self, grasps: GraspSet, T_world_cam: F64, q_current_rad: ArrayLike | None
    ) -> NDArray[np.bool_]:
        """(N,) which of ``grasps`` (world) the plan executes as planned from ``T_world_cam`` (4, 4)."""
        ...


def grasp_correction(c: HannesConfig) -> F64:
    """(3, 3) ``Rz(grasp_correction_rz_deg) Ry(grasp_correction_ry_deg)``: the grasp frame -> desired camera."""
    return rot_z(math.radians(c.grasp_correction_rz_deg)) @ rot_y(math.radians(c.grasp_correction_ry_deg))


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
    targets = np.stack([Rg, Rg @ RZ_PI], axis=1)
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


class CameraPlan:
    """The paper's wrist plan: the IK for the camera pose at the trigger, the forearm where it is.

    Attributes:
        config, kinematics: the hand's.
        R_corr: (3, 3) :func:`grasp_correction`.
        R_ee_grasp: (3, 3) the hand's grasp frame in the hand frame (the one the correction puts on the
            camera): ``R_ee_cam R_corr^T``.
    """

    def __init__(self, config: HannesConfig, kinematics: HannesKinematics) -> None:
        self.config = config
        self.kinematics = kinematics
        self.ik_config = config.ik_config()
        self.R_corr = grasp_correction(config)
        self.R_ee_grasp = kinematics.R_ee_cam @ self.R_corr.T

    def solve(self, R_wc: F64, R_wg: F64, width_m: float, q_start: F64) -> HannesMapping:
        """:meth:`WristPlan.solve`: the IK of the desired camera rotation or its flip (``alternative_rule``)."""
        c = self.config
        R_cam_des = R_wc.T @ R_wg @ self.R_corr
        candidates = [R_cam_des, R_cam_des @ RZ_PI] if c.try_flipped_alternative else [R_cam_des]
        R_base_cam0 = self.kinematics.rotation_base_cam(q_start)
        costs = [math.inf, math.inf]
        results: list[OrientationIKResult | None] = [None, None]
        if c.alternative_rule == "ik":
            solved = [
                solve_orientation(self.kinematics, R_base_cam0 @ R, q_start, self.ik_config) for R in candidates
            ]
            for i, r in enumerate(solved):
                results[i] = r
                costs[i] = r.residual
            chosen = min(range(len(solved)), key=lambda i: rules.ik_choice_key(solved[i], q_start))
        else:
            for i, R in enumerate(candidates):
                costs[i] = rules.alternative_cost(c.alternative_rule, R)
            chosen = 1 if costs[1] < costs[0] else 0
            results[chosen] = solve_orientation(
                self.kinematics, R_base_cam0 @ candidates[chosen], q_start, self.ik_config
            )
        ik = results[chosen]
        assert ik is not None

        ps_deg, fe_deg = (float(v) for v in np.degrees(ik.q_rad))
        return HannesMapping(
            command=rules.wrist_command(c, ps_deg, fe_deg, width_m, ik),
            valid_input=True,
            reason="",
            q_start_rad=q_start,
            R_cam_target=candidates[chosen],
            flipped=chosen == 1,
            alternative_costs=(costs[0], costs[1]),
            ik=ik,
        )

    def closed_form(
        self, grasps: GraspSet, T_world_cam: F64, q_current_rad: ArrayLike | None
    ) -> tuple[F64, NDArray[np.bool_]]:
        """(PS degrees clipped to the limits (N,), whether both closed-form angles are inside the limits (N,)).

        PS is nan for every grasp (and every grasp inside) when ``T_world_cam`` is unusable.
        """
        a = np.asarray(grasps.approaches, dtype=np.float64).reshape(-1, 3)
        b = np.asarray(grasps.baselines, dtype=np.float64).reshape(-1, 3)
        n = len(a)
        R_wc, _ = camera_rotation(np.asarray(T_world_cam, dtype=np.float64), self.config.pose_rotation_tol)
        if n == 0 or R_wc is None:
            return np.full(n, np.nan), np.ones(n, dtype=bool)
        q_start = self.kinematics.start_configuration(q_current_rad)
        q = self.closed_form_q(grasp_rotations(a, b), R_wc, q_start)
        lo_q, hi_q = self.kinematics.q_limits_rad[:, 0], self.kinematics.q_limits_rad[:, 1]
        inside = np.all((q >= lo_q - 1e-9) & (q <= hi_q + 1e-9), axis=1)
        return np.degrees(np.clip(q[:, 0], lo_q[0], hi_q[0])), inside

    def closed_form_q(self, R_wg: F64, R_wc: F64, q_start: F64) -> F64:
        """(N, 2) converged wrist angles of the camera plan for grasp rotations ``R_wg`` (N, 3, 3), radians
        (FE before clipping to its limits, PS not clipped; see :meth:`ps_fe_for_camera_y`).

        The same choice as :meth:`solve` between the desired camera rotation and its flip
        (``alternative_rule`` ``"xz_norm"``, ``"axis_x"`` or ``"angle"`` evaluated exactly; ``"ik"``
        approximated by :func:`~byogg.hand.hannes.rules.flip_by_reach`).
        """
        c = self.config
        kin = self.kinematics
        n = len(R_wg)
        R_des = np.einsum("ji,njk->nik", R_wc, R_wg) @ self.R_corr  # R_wc^T R_wg R_corr
        flip = np.zeros(n, dtype=bool)
        R_b0 = kin.rotation_base_cam(q_start)
        t0 = R_des[:, :, 1] @ R_b0.T  # (N, 3): desired camera y in the base frame (flipped: -t0)
        if c.try_flipped_alternative:
            if c.alternative_rule == "ik":
                qa = self.ps_fe_for_camera_y(t0, q_start)
                qb = self.ps_fe_for_camera_y(-t0, q_start)
                flip = rules.flip_by_reach(qa, qb, kin.q_limits_rad, q_start)
            else:
                cost0 = rules.alternative_costs(c.alternative_rule, R_des)
                cost1 = rules.alternative_costs(c.alternative_rule, R_des @ RZ_PI)
                flip = cost1 < cost0
        t = np.where(flip[:, None], -t0, t0)
        return self.ps_fe_for_camera_y(t, q_start)

    def ps_fe_for_camera_y(self, t: F64, q_start: F64) -> F64:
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

    def executable_mask(
        self, grasps: GraspSet, T_world_cam: F64, q_current_rad: ArrayLike | None
    ) -> NDArray[np.bool_]:
        """:meth:`WristPlan.executable_mask`: :func:`~byogg.hand.hannes.rules.executable_camera_plan` of the
        closed form (every grasp when neither rule is on)."""
        c = self.config
        n = len(grasps.widths_m)
        if (not c.right_hand_fold_wps and not c.executable_within_limits) or n == 0:
            return np.ones(n, dtype=bool)
        ps, inside = self.closed_form(grasps, T_world_cam, q_current_rad)
        return rules.executable_camera_plan(c, ps, inside, grasps.widths_m)


class ForearmChoice(NamedTuple):
    """The best forearm-swing plan of each of N grasps, arrays (N,).

    ``ps_deg`` is the plan's PS before the rules, ``roll_rad`` the turn about the forearm the rules leave
    (``|commanded PS - PS|``), ``variant`` 1 for the symmetric grasp.
    """

    ps_deg: F64
    fe_deg: F64
    swing_rad: F64
    roll_rad: F64
    variant: NDArray[np.intp]


class ForearmSwingPlan:
    """The wrist plan for the forearm pose at the grasp (module docstring); it uses the camera plan's FE
    as a reference (``plan_fe_weight``)."""

    def __init__(self, camera: CameraPlan) -> None:
        self.camera = camera
        self.config = camera.config
        self.kinematics = camera.kinematics
        lo, hi = (math.radians(v) for v in self.config.wfe_limits_deg)
        step = math.radians(self.config.plan_fe_step_deg)
        self.fe_grid_rad = np.linspace(lo, hi, max(2, int(round((hi - lo) / step)) + 1))

    def choose(self, R_wg: F64, R_wc: F64, q_start: F64, widths_m: F64) -> ForearmChoice:
        """The plan of least :func:`~byogg.hand.hannes.rules.forearm_plan_cost` of each grasp ``R_wg``
        (N, 3, 3), widths (N,) metres; ties go to the FE nearer the start configuration."""
        c = self.config
        lo, hi = (math.radians(v) for v in c.wfe_limits_deg)
        fe_grid = self.fe_grid_rad
        R_wf = R_wc @ self.kinematics.rotation_base_cam(q_start).T
        plans = forearm_plans(R_wg, R_wf, self.camera.R_ee_grasp, fe_grid)
        ps_deg = np.degrees(plans.ps_rad)
        w = np.asarray(widths_m, dtype=np.float64).reshape(-1, 1, 1)
        roll = np.radians(np.abs(rules.ps_command_deg(c, ps_deg, w) - ps_deg))
        # the camera plan's FE (clipped): the plan stays near the forearm motion the authors' mapping asks for
        fe_ref = np.clip(self.camera.closed_form_q(R_wg, R_wc, q_start)[:, 1], lo, hi).reshape(-1, 1, 1)
        cost = rules.forearm_plan_cost(c, plans.swing_rad, roll, fe_grid, fe_ref, q_start[1])
        if not c.try_flipped_alternative:
            cost[:, 1] = np.inf
        n = len(R_wg)
        k = np.argmin(cost.reshape(n, -1), axis=1)
        v, f = np.unravel_index(k, cost.shape[1:])
        rows = np.arange(n)
        return ForearmChoice(
            ps_deg=ps_deg[rows, v, f],
            fe_deg=np.degrees(fe_grid[f]),
            swing_rad=plans.swing_rad[rows, v, f],
            roll_rad=roll[rows, v, f],
            variant=v,
        )

    def solve(self, R_wc: F64, R_wg: F64, width_m: float, q_start: F64) -> HannesMapping:
        """:meth:`WristPlan.solve`: the best plan; its "IK result" records the plan (no iteration)."""
        kin = self.kinematics
        R_corr = self.camera.R_corr
        ch = self.choose(R_wg[None], R_wc, q_start, np.array([width_m]))
        ps_deg, fe_deg = float(ch.ps_deg[0]), float(ch.fe_deg[0])
        q = np.radians([ps_deg, fe_deg])
        R_target = R_wg @ RZ_PI if ch.variant[0] == 1 else R_wg
        # what is left for the arm with the wrist at q and the forearm where it is now (swing, plus the roll)
        R_hand_now = R_wc @ kin.rotation_base_cam(q_start).T @ kin.rotation_base_cam(q)
        R_left = (R_hand_now @ R_corr.T).T @ R_target  # hand grasp frame = camera R_corr^T
        ik = OrientationIKResult(
            q_rad=q,
            success=True,
            iterations=0,
            residual=float(ch.roll_rad[0]),
            reason=f"forearm_swing plan: swing {math.degrees(float(ch.swing_rad[0])):.1f} deg",
            rotation_error_rad=float(np.linalg.norm(so3_log(R_left))),
        )
        return HannesMapping(
            command=rules.wrist_command(self.config, ps_deg, fe_deg, width_m, ik),
            valid_input=True,
            reason="",
            q_start_rad=q_start,
            R_cam_target=R_wc.T @ R_target @ R_corr,
            flipped=bool(ch.variant[0] == 1),
            ik=ik,
            forearm_swing_rad=float(ch.swing_rad[0]),
        )

    def executable_mask(
        self, grasps: GraspSet, T_world_cam: F64, q_current_rad: ArrayLike | None
    ) -> NDArray[np.bool_]:
        """:meth:`WristPlan.executable_mask`: :func:`~byogg.hand.hannes.rules.executable_forearm_plan` of
        each grasp's best plan (every grasp when ``T_world_cam`` is unusable)."""
        a = np.asarray(grasps.approaches, dtype=np.float64).reshape(-1, 3)
        n = len(a)
        R_wc, _ = camera_rotation(np.asarray(T_world_cam, dtype=np.float64), self.config.pose_rotation_tol)
        if n == 0 or R_wc is None:
            return np.ones(n, dtype=bool)
        R_wg = grasp_rotations(a, np.asarray(grasps.baselines, dtype=np.float64).reshape(-1, 3))
        q_start = self.kinematics.start_configuration(q_current_rad)
        ch = self.choose(R_wg, R_wc, q_start, np.asarray(grasps.widths_m, dtype=np.float64))
        return rules.executable_forearm_plan(self.config, ch.roll_rad, ch.swing_rad)
