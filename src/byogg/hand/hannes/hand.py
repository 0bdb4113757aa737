"""The Hannes hand model: checks the inputs, runs the configured wrist plan, builds the clamped command.

Implements :class:`byogg.hand.base.PlanningHandModel` (so also :class:`~byogg.hand.base.HandModel`) and
registers it as ``hannes`` in :data:`byogg.hand.base.HAND`.
"""

from __future__ import annotations

import logging
import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

from byogg.errors import ShapeError
from byogg.hand.base import HAND
from byogg.hand.hannes import limits
from byogg.hand.hannes.config import HannesConfig
from byogg.hand.hannes.frames import camera_rotation, grasp_rotation
from byogg.hand.hannes.kinematics import HannesKinematics
from byogg.hand.hannes.limits import HannesLimits
from byogg.hand.hannes.plans import CameraPlan, ForearmSwingPlan, HannesMapping, WristPlan
from byogg.hand.ik import OrientationIKResult
from byogg.types import Grasp, GraspSet, HandCommand

__all__ = ["HannesHand"]

log = logging.getLogger(__name__)

F64 = NDArray[np.float64]


class HannesHand:
    """Hannes hand model: home pose, grasp -> pre-shape mapping, command limits.

    Every :class:`HandCommand` this class builds goes through :func:`byogg.hand.hannes.limits.clamp_command`,
    so all outputs are finite and inside :attr:`limits` whatever the input.

    Attributes:
        config: the :class:`HannesConfig`.
        kinematics: the wrist's :class:`HannesKinematics`.
        limits: the :class:`HannesLimits` every command is inside.
        q_home_rad: (2,) read-only home configuration (PS, FE), radians: the plans' start without a reading.
        R_ee_grasp: (3, 3) the hand's grasp frame in the hand frame (the one the mapping puts on a grasp).
        plan: the wrist plan ``config.wrist_plan`` names (:mod:`byogg.hand.hannes.plans`).
    """

    def __init__(self, config: HannesConfig | None = None) -> None:
        self.config = config or HannesConfig()
        self.kinematics = HannesKinematics(self.config)
        self.limits = HannesLimits.from_config(self.config)
        self.q_home_rad = self.kinematics.q_home_rad
        self._camera = CameraPlan(self.config, self.kinematics)
        self.R_ee_grasp = self._camera.R_ee_grasp
        self.plan: WristPlan = (
            ForearmSwingPlan(self._camera) if self.config.wrist_plan == "forearm_swing" else self._camera
        )

    # ------------------------------------------------------------ the command boundary (limits.py)
    def angles_from_command(self, wps_cmd: float, wfe_cmd: float) -> tuple[float, float]:
        """:func:`byogg.hand.hannes.limits.angles_from_command` with this hand's config."""
        return limits.angles_from_command(self.config, wps_cmd, wfe_cmd)

    def fingers_cmd_from_width(self, width_m: float) -> float:
        """:func:`byogg.hand.hannes.limits.fingers_cmd_from_width` with this hand's config.

        Example:
            >>> hand = HannesHand()
            >>> hand.fingers_cmd_from_width(0.08), hand.fingers_cmd_from_width(0.0)
            (25.0, 70.0)
        """
        return limits.fingers_cmd_from_width(self.config, width_m)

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
        """:func:`byogg.hand.hannes.limits.clamp_command` with this hand's config (the result is inside
        :attr:`limits`)."""
        return limits.clamp_command(self.config, wps_cmd, wfe_cmd, fingers_cmd, wps_deg=wps_deg, wfe_deg=wfe_deg, ik=ik)

    def command_from_angles(
        self, wps_deg: float, wfe_deg: float, fingers: float, *, ik: OrientationIKResult | None = None
    ) -> HandCommand:
        """:func:`byogg.hand.hannes.limits.command_from_angles` with this hand's config (no mapping rules)."""
        return limits.command_from_angles(self.config, wps_deg, wfe_deg, fingers, ik=ik)

    # ------------------------------------------------------------------ HandModel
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

    # ---------------------------------------------------------- PlanningHandModel
    def solve(
        self, grasp: Grasp, T_world_cam: NDArray[np.float64], q_current_rad: ArrayLike | None = None
    ) -> HannesMapping:
        """:meth:`map_grasp` with every intermediate decision (see :class:`HannesMapping`)."""
        q_start = self.kinematics.start_configuration(q_current_rad)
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
        R_wc, why = camera_rotation(T, self.config.pose_rotation_tol)
        R_wg = None
        if R_wc is not None:
            R_wg, why = grasp_rotation(a, b)
        width = limits.finite_or_none(grasp.width_m)
        if R_wg is not None and width is None:
            why = "width_m is not finite"
        if R_wc is None or R_wg is None or width is None:
            return self._home_mapping(why, q_start)
        return self.plan.solve(R_wc, R_wg, width, q_start)

    def wps_unfolded_deg(
        self, grasps: GraspSet, T_world_cam: NDArray[np.float64], q_current_rad: ArrayLike | None = None
    ) -> F64:
        """PS the camera plan's IK reaches for every grasp, before the mapping rules (closed form).

        Vectorised, for every approach frame. It makes the same choice as :meth:`solve` between the
        desired camera rotation and its flipped alternative (``alternative_rule`` ``"xz_norm"``,
        ``"axis_x"`` or ``"angle"`` evaluated exactly; ``"ik"`` approximated by "inside the limits, then
        the smaller joint motion"), then solves the converged state of the loop in closed form: the loop
        drives the camera x and z rotation errors to zero, so it ends with the camera y axis (the
        fingers' closing direction) on the target's y axis ``t`` (in the base frame); with
        ``R_base_cam(q) = Ry(q_ps) Rz(-q_fe) R_ee_cam``, FE is fixed by ``t_y`` and PS by ``(t_x, t_z)``.
        Angles are clipped to the joint limits like the loop's. The camera plan whatever ``wrist_plan``.

        Args:
            grasps: N candidates (a :class:`byogg.types.GraspSet`, world = F0 frame).
            T_world_cam: (4, 4) camera pose the mapping would use.
            q_current_rad: (2,) wrist configuration the IK starts from; default the model home angles.

        Returns:
            (N,) PS in degrees (nan for every grasp when ``T_world_cam`` is unusable: the mapping then
            returns home).
        """
        return self._camera.closed_form(grasps, T_world_cam, q_current_rad)[0]

    def executable_mask(
        self, grasps: GraspSet, T_world_cam: NDArray[np.float64], q_current_rad: ArrayLike | None = None
    ) -> NDArray[np.bool_]:
        """Which grasps the hand executes as planned: (N,) bool.

        With the camera plan and the right-hand rule (``right_hand_fold_wps``) a grasp whose unfolded PS
        (:meth:`wps_unfolded_deg`) is above ``executable_wps_tol_deg`` is commanded at ``-PS``: the
        fingers close across a mirrored axis. Narrow grasps (the "always pinch" rule, PS forced to 0)
        are executable; with the rule off, or with an unusable camera pose, every grasp is. With
        ``executable_within_limits`` a grasp whose closed-form wrist angles lie beyond the joint limits
        is not executable either (whatever the rule). With ``wrist_plan = "forearm_swing"``: the best plan
        leaves at most twice ``executable_wps_tol_deg`` of roll and needs at most ``plan_max_swing_deg``
        of swing (:func:`byogg.hand.hannes.rules.executable_forearm_plan`).

        Cost: median 0.59 ms for 200 grasps with the camera plan, 4.2 ms with the forearm-swing plan, on
        the 2-core CPU (vectorised, no IK loop; ``benchmarks/bench_executable_mask.py``); the pipeline
        computes it once, on the trigger frame.
        """
        return self.plan.executable_mask(grasps, T_world_cam, q_current_rad)

    # ------------------------------------------------------------------ private
    def _home_mapping(self, why: str, q_start: F64) -> HannesMapping:
        """The mapping of an unusable input: the home command, with an IK result that says why."""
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
            home.wps_cmd, home.wfe_cmd, home.fingers_cmd, wps_deg=home.wps_deg, wfe_deg=home.wfe_deg, ik=ik
        )
        return HannesMapping(command=cmd, valid_input=False, reason=why, q_start_rad=q_start, R_cam_target=np.eye(3))


@HAND.register(
    "hannes",
    config=HannesConfig,
    summary="IIT Hannes: 2R wrist (PS, FE) + fingers; grasp -> pre-shape by the paper's Jacobian loop",
)
def _make_hannes(cfg: HannesConfig) -> HannesHand:
    return HannesHand(cfg)
