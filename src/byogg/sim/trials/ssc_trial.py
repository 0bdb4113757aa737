"""A CC-SSC or B-SSC trial (:mod:`byogg.sim.ssc`): part of the reach, the wrist DoF by DoF, the wrap, the close.

The user makes the same reach as the byogg user but stops short of the target, orients the wrist to the
object's grasp axis DoF by DoF with proportional EMG (switching by co-contraction or button), wraps the hand
around the target (:func:`byogg.sim.trials.wrap.wrap`) onto their ideal grasp and closes it by EMG.
"""

from __future__ import annotations

import logging

import numpy as np

from byogg.hand.base import HandModel, PlanningHandModel
from byogg.sim.judge import JudgeResult
from byogg.sim.ssc import SscUser
from byogg.sim.trials.attempts import clearance, note_wrap, rewrap_attempts, run_attempts
from byogg.sim.trials.result import TrialResult, TrialSpec, end_row
from byogg.sim.trials.world import World
from byogg.sim.trials.wrap import wrap
from byogg.types import Grasp

__all__ = ["SscTrial", "ssc_target_q", "ssc_target_rotation", "wrist_target_rad"]

log = logging.getLogger(__name__)


def ssc_target_rotation(w: World) -> np.ndarray:
    """(3, 3) the hand rotation of the SSC user's ideal grasp (MuJoCo world): approach = the reach's, closing
    axis horizontal."""
    a = np.asarray(w.plan.approach_mj, dtype=np.float64)
    b = np.cross(a, np.array([0.0, 0.0, 1.0]))
    b = b / np.linalg.norm(b) if np.linalg.norm(b) > 1e-6 else np.array([1.0, 0.0, 0.0])
    return np.stack([b, np.cross(a, b), a], 1)


def wrist_target_rad(hand: HandModel, g: Grasp, q_now_rad: np.ndarray) -> np.ndarray:
    """(2,) the wrist angles (PS, FE; radians) a user aims for to grasp ``g`` (camera frame = world).

    A :class:`byogg.hand.base.PlanningHandModel` gives its IK solution (before any rule folds it into the
    command), or ``q_now_rad`` when its IK had no usable input. A plain :class:`byogg.hand.base.HandModel` has
    no IK to show: the angles of its command (:meth:`~byogg.hand.base.HandModel.map_grasp`), inside the limits.
    """
    if isinstance(hand, PlanningHandModel):
        plan = hand.solve(g, np.eye(4), q_now_rad)
        return np.asarray(plan.ik.q_rad if plan.ik is not None else q_now_rad, dtype=np.float64)
    cmd = hand.map_grasp(g, np.eye(4))
    return np.radians(np.array([cmd.wps_deg, cmd.wfe_deg], dtype=np.float64))


def ssc_target_q(w: World) -> np.ndarray:
    """(2,) the wrist configuration the SSC user aims for (radians): the hand model's wrist for the ideal grasp of
    the target (:func:`ssc_target_rotation`) at its intended part, from where the reach ended
    (:func:`wrist_target_rad`; for the Hannes: its IK, unfolded)."""
    R_H = ssc_target_rotation(w)
    T_cam = w.sim.T_mj_cam()
    R = T_cam[:3, :3].T
    g = Grasp(
        contact_m=R @ (w.plan.contact_mj - T_cam[:3, 3]),
        approach=R @ R_H[:, 2],
        baseline=R @ R_H[:, 0],
        width_m=0.06,
        score=1.0,
    )
    return wrist_target_rad(w.hand, g, w.sim.wrist_q())


class SscTrial:
    """One SSC trial in a world: the SSC user (:class:`byogg.sim.ssc.SscUser`) drives the simulated hand.

    Further attempts (``trial.retry.max_attempts``) as ``trial.retry.ssc`` says: ``"rewrap"``, the hand opened
    and re-wrapped with the wrist left where it is (:func:`byogg.sim.trials.attempts.rewrap_attempts`);
    ``"rereach"``, after any failed attempt the hand opened, taken back for a new reach
    (:meth:`byogg.sim.trials.world.World.new_reach`) and the wrist set again for it.
    """

    def __init__(self, w: World, spec: TrialSpec, res: TrialResult) -> None:
        self.w, self.spec, self.res = w, spec, res
        tc, sim = w.cfg.trial, w.sim
        lims = np.array([w.hand.config.wps_limits_deg, w.hand.config.wfe_limits_deg], dtype=np.float64)
        self.user = SscUser(
            w.subject,
            tc.ssc,  # its switch is the study's method's (StudyConfig)
            w.rng_method,
            spec.session_index,
            self._advance,
            lambda: w.t,
            np.degrees(sim.wrist_q()),
            float(sim.fingers_cmd),
            w.hand.config.fingers_cmd_limits,
            lims,
            cocontraction=tc.cocontraction,
        )

    def _advance(self, dt: float, q_deg: np.ndarray, fingers_cmd: float) -> tuple[np.ndarray, float]:
        """The physics under the user's EMG: the wrist and finger commands for ``dt`` seconds."""
        sim = self.w.sim
        sim.set_wrist_rad(np.radians(q_deg))
        sim.set_fingers_cmd(fingers_cmd)
        self.w.step_time(dt)
        return np.degrees(sim.wrist_q()), sim.finger_speed()

    def run(self) -> TrialResult:
        """Every attempt of the trial; returns the finished row."""
        if self.w.cfg.trial.retry.ssc == "rewrap":  # the re-wraps are made within the one attempt
            return end_row(self.res, self.attempt(1), self.w.t)
        return run_attempts(self.w, self.res, self.attempt, self.restart)

    def restart(self) -> bool:
        """The user sees the attempt failed, opens the hand and takes it back for a new reach."""
        self.user.react()
        self.user.open_hand()
        return self.w.new_reach()

    def attempt(self, n: int) -> JudgeResult | str:
        """Attempt ``n`` along the world's reach; the judge's result or why it ended before (``"timeout"``). The
        trial's start (the first EMG) is the first attempt's."""
        w, res, user = self.w, self.res, self.user
        tc = w.cfg.trial
        # 1. the reach (wrist at home), stopping short of the target
        user.react()
        n_reach = max(2, int(round(tc.ssc.reach_fraction * len(w.forearm_path))))
        w.follow_path(w.forearm_path[:n_reach], 30.0)
        q_goal = np.degrees(ssc_target_q(w))
        # 2. the wrist, DoF by DoF (only those that need it), then back to the hand
        for k, dof in enumerate(("wps", "wfe")):
            if abs(q_goal[k] - user.q_meas[k]) > w.subject.wrist_tol_deg:
                if user.log.first_emg_s is None:
                    user.log.first_emg_s = w.t
                user.switch_to(dof)
                user.adjust(dof, float(q_goal[k]))
            if w.t > tc.max_trial_s:
                break
        user.switch_to("hand")
        if n == 1:
            res.start_s = res.t_first_emg_s = float(
                user.log.first_emg_s if user.log.first_emg_s is not None else w.t
            )
        res.switches, res.missed_switches, res.false_switches = (
            user.log.switches,
            user.log.missed_switches,
            user.log.false_switches,
        )
        q = w.sim.wrist_q()
        res.wps_deg, res.wfe_deg = float(np.degrees(q[0])), float(np.degrees(q[1]))
        if w.t > tc.max_trial_s:
            return "timeout"
        # 3. wrap, close by EMG, judge
        user.react()
        note_wrap(
            res,
            wrap(w, q, w.plan.aim_mj, ssc_target_rotation(w), w.plan.approach_mj, w.subject.wrap_speed_mps),
        )
        user.react()
        user.close_hand()
        log.debug("trial %d: closed, contacts %s", self.spec.trial, w.sim.contacts_with(w.target.body_id))
        res.fingers_cmd = int(round(user.fingers))
        w.step_time(w.subject.reaction_s(w.rng_user))
        if w.t > tc.max_trial_s:
            return "timeout"
        j = w.judge()
        if tc.retry.ssc != "rewrap":
            return j
        j, res.attempts = rewrap_attempts(
            w, j, lambda k: self._rewrap(k, q), max_attempts=tc.retry.max_attempts
        )
        return j

    def _rewrap(self, n: int, q: np.ndarray) -> None:
        """Open (EMG), re-wrap (wrist unchanged), close (EMG)."""
        w, user = self.w, self.user
        user.open_hand()
        G2, R2 = w.follow_target(w.plan.aim_mj, ssc_target_rotation(w))
        user.react()
        info = wrap(
            w,
            q,
            G2,
            R2,
            w.plan.approach_mj,
            w.subject.wrap_speed_mps,
            clearance=clearance(n, w.cfg.trial.retry),
        )
        note_wrap(self.res, info)
        user.react()
        user.close_hand()
