"""A byogg (shared autonomy) trial: trigger, reference frame and grasps, approach, wrap, the controller's close.

The user co-contracts (EMG envelopes into the controller's co-contraction trigger); on the trigger the
pipeline (any registered depth / grasps / odometry / hand) takes the palm camera's frame, then tracks every
rendered frame of the approach; when the distance trigger fires the selected grasp is mapped to the hand
(:meth:`byogg.pipeline.Pipeline.map_grasp`) and the real :class:`byogg.control.Controller` executes it on the
simulated hand: wrist pre-shape, t_grasp, close. Meanwhile the user wraps the hand around the target
(:func:`byogg.sim.trials.wrap.wrap`), onto the selected grasp where it really is (from the camera pose at the
reference frame), and the judge lifts.

A pipeline component that raises a :class:`byogg.errors.ByoggError` at the trigger ends the attempt
(failure ``pipeline: <error>``); any other exception is a bug and ends the study.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass, field

import numpy as np

from byogg.control import Controller, ControllerConfig, RequestGrasps
from byogg.control.emg import CoContractionDetector
from byogg.errors import ByoggError
from byogg.geometry.se3 import inverse
from byogg.hand.base import PlanningHandModel
from byogg.pipeline import Pipeline
from byogg.sim.judge import JudgeResult
from byogg.sim.trials.aim import grasp_in_mj, seen_grasp_centre
from byogg.sim.trials.attempts import clearance, note_wrap, rewrap_attempts, run_attempts
from byogg.sim.trials.result import TrialResult, TrialSpec, end_row
from byogg.sim.trials.world import World
from byogg.sim.trials.wrap import wrap
from byogg.sim.users import EMG_RATE_HZ, EmgSynth
from byogg.types import ControllerState, Grasp, HandCommand

__all__ = ["ApproachState", "ByoggTrial"]

log = logging.getLogger(__name__)

_FPS = 30.0  # the palm camera's frame rate along the approach


@dataclass
class ApproachState:
    """What one attempt's approach has seen so far.

    Attributes:
        T_mj_ref: (4, 4) where the reference frame's camera really was (MuJoCo world): F0's, or that of the
            later frame whose grasps the pipeline took.
        frames: frames the pipeline has seen (the reference frame included).
        cmd: the hand command, once the distance trigger fired.
        grasp: the selected grasp, in the reference camera's frame.
        min_distance_m: the closest the selection came to a grasp (for the log).
        T_mj_at: where each approach frame really was, by its time stamp (kept while the pipeline awaits grasps).
    """

    T_mj_ref: np.ndarray
    frames: int = 1
    cmd: HandCommand | None = None
    grasp: Grasp | None = None
    min_distance_m: float = math.inf
    T_mj_at: dict[float, np.ndarray] = field(default_factory=dict)


@dataclass(frozen=True)
class _Aim:
    """Where the hand goes once the distance trigger fired: the wrist target, the grasp in the world."""

    cmd: HandCommand
    q_final_rad: np.ndarray
    G_mj: np.ndarray
    R_H_des: np.ndarray


class ByoggTrial:
    """One byogg trial in a world, with a pipeline (reset by each attempt) and the real controller.

    Further attempts (``trial.retry.max_attempts``) as ``trial.retry.byogg`` says: ``"retrigger"``, after any
    attempt that did not hold the object (no grasps, no distance trigger, not lifted) the user lets the
    controller end its run (hand home), takes the hand back for a new reach and triggers again
    (:meth:`restart`); ``"rewrap"``, only after a failed lift, the same wrist re-wrapped
    (:func:`byogg.sim.trials.attempts.rewrap_attempts`).

    The pipeline's hand may be any :class:`byogg.hand.base.HandModel`; the trial only needs ``map_grasp``
    (through the pipeline). A :class:`byogg.hand.base.PlanningHandModel` also has its IK written to the debug log.
    """

    def __init__(self, w: World, spec: TrialSpec, res: TrialResult, pipe: Pipeline) -> None:
        self.w, self.spec, self.res, self.pipe = w, spec, res, pipe
        tc = w.cfg.trial
        self.requested: list[RequestGrasps] = []
        ccfg = ControllerConfig(
            t_grasp_s=tc.byogg.t_grasp_s,
            hold_s=max(5.0, tc.judge.lift_s + tc.judge.hold_s + 2.5),
            approach_timeout_s=15.0,
            thumb_preshape="pinch",
        )
        self.ctl = Controller(
            w.sim,
            ccfg,
            trigger=CoContractionDetector(tc.cocontraction),
            on_action=lambda a: self.requested.append(a) if isinstance(a, RequestGrasps) else None,
        )
        self.emg = EmgSynth(w.subject, w.rng_user, spec.session_index)
        self.t_trigger = math.nan

    def run(self) -> TrialResult:
        """Every attempt of the trial; returns the finished row."""
        if self.w.cfg.trial.retry.byogg == "rewrap":  # the re-wraps are made within the one attempt
            return end_row(self.res, self.attempt(1), self.w.t)
        return run_attempts(self.w, self.res, self.attempt, self.restart)

    def attempt(self, n: int) -> JudgeResult | str:
        """Attempt ``n`` from the user's co-contraction to the judge; the judge's result, or why the attempt
        ended before it. The trial's start and trigger times are the first attempt's."""
        self.pipe.reset()
        self.requested.clear()
        first = n == 1
        if not self._trigger(first):
            return "no_trigger"
        reason, T_mj_F0 = self._reference()
        if reason:
            return reason
        st = self._approach(T_mj_F0)
        w, res, ctl = self.w, self.res, self.ctl
        cmd = st.cmd
        if cmd is None or ctl.state is not ControllerState.GRASPING:
            if ctl.state is ControllerState.APPROACH:
                ctl.abort(w.t)
            if not len(self.pipe.reference.grasps):  # no later frame gave a grasp either
                return "no_grasps"
            status = str(ctl.status) if ctl.status is not None else "not_reached"
            return "approach: " + (status if status != "aborted" else "no distance trigger")
        res.wps_deg, res.wfe_deg, res.fingers_cmd = (
            float(cmd.wps_deg),
            float(cmd.wfe_deg),
            int(cmd.fingers_cmd),
        )
        return self._grasp(st, cmd)

    def _trigger(self, first: bool) -> bool:
        """Co-contractions until the controller asks for grasps (a miss is repeated after a pause, 6 tries)."""
        w, res, ctl, emg = self.w, self.res, self.ctl, self.emg
        dt_emg = 1.0 / EMG_RATE_HZ
        w.step_time(w.subject.reaction_s(w.rng_user))
        t_first = None
        for _try in range(6):
            acts, _leak = emg.cocontraction()
            for a in acts:
                if t_first is None:
                    t_first = w.t
                e_o, e_c = emg.sample(float(a[0]), float(a[1]))
                ctl.update_emg(w.t, e_o, e_c)
                w.step_time(dt_emg)
                if self.requested:
                    break
            if self.requested:
                break
            pause_s = float(w.rng_user.uniform(0.6, 1.2))  # the user notices nothing happened and retries
            for _ in range(int(round(pause_s / dt_emg))):
                e_o, e_c = emg.sample(0.0, 0.0)
                ctl.update_emg(w.t, e_o, e_c)
                w.step_time(dt_emg)
        if first:
            res.t_first_emg_s = float(t_first) if t_first is not None else float("nan")
        if not self.requested:
            if first:
                res.start_s = res.t_first_emg_s
            return False
        self.t_trigger = w.t
        if first:
            res.t_trigger_s = res.start_s = float(self.t_trigger)
        return True

    def _reference(self) -> tuple[str, np.ndarray]:
        """The reference frame F0 and its grasps: ``("", T_mj_F0)``, or ``(failure reason, T_mj_F0)``."""
        w, res, ctl, pipe = self.w, self.res, self.ctl, self.pipe
        frame0 = w.render_frame(0)
        T_mj_F0 = w.sim.T_mj_cam()  # where the reference frame really is (the user sees the object, not F0)
        try:
            ref = pipe.on_trigger(frame0)
        except ByoggError as exc:  # a component refusing this frame is a failed attempt; a bug is not caught
            log.warning("trial %d: pipeline failed at the trigger: %s", self.spec.trial, exc)
            ctl.abort(w.t)
            return f"pipeline: {type(exc).__name__}", T_mj_F0
        res.n_grasps = len(ref.grasps)
        res.cloud_samples = int(ref.grasp_attempts)
        if len(ref.grasps) or not pipe.awaiting_grasps:
            ctl.grasps_ready(w.t, len(ref.grasps))
            if ctl.state is not ControllerState.APPROACH:
                return "no_grasps", T_mj_F0
        return "", T_mj_F0

    def _approach(self, T_mj_F0: np.ndarray) -> ApproachState:
        """Render, track and select along the reach until the distance trigger (or the reach's end, where the
        user edges closer); while the reference has no grasp the pipeline tries later frames as the reference
        (``search_every_frames``; the world stays F0)."""
        w, ctl = self.w, self.ctl
        w.step_time(0.15)  # the user starts moving
        st = ApproachState(T_mj_ref=T_mj_F0)
        hit = w.follow_path(w.forearm_path, _FPS, lambda k: self._on_frame(st, k))
        if hit is None and ctl.state is ControllerState.APPROACH:
            self._edge_closer(st)
        self.res.n_frames, self.res.searches = int(st.frames), self.pipe.searches
        log.debug("trial %d: closest grasp during the approach %.3f m", self.spec.trial, st.min_distance_m)
        self.res.approach_s = float(w.t - self.t_trigger)
        return st

    def _on_frame(self, st: ApproachState, k: int) -> bool:
        """Frame ``k`` of the approach through the pipeline and the controller; True: the approach is over."""
        w, res, ctl, pipe = self.w, self.res, self.ctl, self.pipe
        frame = w.render_frame(k)
        if pipe.awaiting_grasps:
            st.T_mj_at[frame.timestamp_s] = w.sim.T_mj_cam()
        step = pipe.track(frame)
        st.frames += 1
        if (
            step.new_reference
        ):  # a later frame's grasps, computed while the hand moved on: where it really was
            st.T_mj_ref = st.T_mj_at[pipe.reference.frame.timestamp_s]
            res.n_grasps = len(pipe.reference.grasps)
            res.cloud_samples = int(pipe.reference.grasp_attempts)
            ctl.grasps_ready(w.t, len(pipe.reference.grasps))
        ctl.tracking(w.t, step.odometry.tracking_ok)
        if ctl.state is not ControllerState.APPROACH:
            return True
        sel = step.selection
        st.min_distance_m = min(st.min_distance_m, sel.distance_m)
        if sel.triggered and sel.index is not None:
            cmd, _ = pipe.map_grasp(sel.index, step.odometry.T_world_cam)
            st.cmd = cmd
            st.grasp = pipe.reference.grasps_in_reference()[sel.index]  # in the reference camera
            if log.isEnabledFor(logging.DEBUG):
                self._log_selected(sel.index, step.odometry.T_world_cam, cmd)
            ctl.distance_reached(w.t, cmd)
            return True
        return False

    def _edge_closer(self, st: ApproachState) -> None:
        """The hand does not respond at the end of the reach: the user edges it slowly closer along their
        approach (at most ``creep_m`` over ``max_wait_s``; stops if the hand touches anything) before giving up."""
        w, tc = self.w, self.w.cfg.trial
        last = w.forearm_path[-1]
        n_hold = int(round(tc.byogg.max_wait_s * _FPS))
        u = np.asarray(w.plan.approach_mj, dtype=np.float64)
        hold = np.array([last] * n_hold)
        for k in range(n_hold):
            hold[k][:3, 3] += tc.byogg.creep_m * (k + 1) / n_hold * u / max(np.linalg.norm(u), 1e-9)
        w.follow_path(
            hold, _FPS, lambda k: self._on_frame(st, k) or w.sim.contact_force_other() > tc.user.stop_force_n
        )

    def _log_selected(self, index: int, T_world_cam: np.ndarray, cmd: HandCommand) -> None:
        g = self.pipe.reference.grasps[index]
        hand = self.pipe.hand
        ik = hand.solve(g, T_world_cam).ik if isinstance(hand, PlanningHandModel) else None
        T_w = self.w.sim.T_mj_cam() @ inverse(np.asarray(T_world_cam))  # mj <- F0 world (estimated)
        log.debug(
            "trial %d: grasp w=%.3f baseline_mj %s approach_mj %s; IK q %s deg ok=%s res=%.3f; cmd %s",
            self.spec.trial,
            g.width_m,
            np.round(T_w[:3, :3] @ g.baseline, 2),
            np.round(T_w[:3, :3] @ g.approach, 2),
            np.round(np.degrees(ik.q_rad), 1) if ik else None,
            ik.success if ik else None,
            ik.residual if ik else float("nan"),
            (cmd.wps_deg, cmd.wfe_deg, cmd.fingers_cmd),
        )

    def _grasp(self, st: ApproachState, cmd: HandCommand) -> JudgeResult | str:
        """The user wraps the hand around the target while the controller runs its timers; the controller
        closes the hand; the judge. With ``retry.byogg = "rewrap"`` the re-wraps after a failed lift."""
        w, res, tick = self.w, self.res, self.ctl.tick
        tc = w.cfg.trial
        w.step_time(w.subject.reaction_s(w.rng_user))
        tick(w.t)
        assert st.grasp is not None
        ref, T_mj_ref = self.pipe.reference, st.T_mj_ref
        q_final = w.sim.wrist_targets_rad(cmd)
        G_mj, R_H_des = grasp_in_mj(st.grasp, T_mj_ref)
        if tc.byogg.user_corrects_depth:
            c_ref, res.aim_shift_m = seen_grasp_centre(st.grasp, ref.frame.depth_sensor_m, ref.depth)
            if res.aim_shift_m != 0.0:
                G_mj = T_mj_ref[:3, :3] @ c_ref + T_mj_ref[:3, 3]
        info = wrap(w, q_final, G_mj, R_H_des, w.plan.approach_mj, w.subject.wrap_speed_mps, tick=tick)
        note_wrap(res, info)
        if log.isEnabledFor(logging.DEBUG):
            TH = w.sim.T_mj_grasp()
            log.debug(
                "trial %d: wrap %s, G - aim %s, wrist %s deg, hand closing %s approach %s",
                self.spec.trial,
                info,
                np.round(TH[:3, 3] - w.plan.aim_mj, 3),
                np.round(np.degrees(w.sim.wrist_q()), 1),
                np.round(TH[:3, 0], 2),
                np.round(TH[:3, 2], 2),
            )
        # wait for the controller's close (t_grasp after the wrist command) and the fingers
        while not w.sim.log or w.sim.log[-1][0] != "close_fingers":
            w.step_time(0.01)
            tick(w.t)
            if w.t > tc.max_trial_s:
                return "timeout"
        w.wait_fingers(tick=tick)
        log.debug("trial %d: closed, contacts %s", self.spec.trial, w.sim.contacts_with(w.target.body_id))
        w.step_time(w.subject.reaction_s(w.rng_user))  # the user sees the hand closed
        tick(w.t)
        j = w.judge(tick=tick)
        if tc.retry.byogg == "rewrap":
            aim = _Aim(cmd=cmd, q_final_rad=q_final, G_mj=G_mj, R_H_des=R_H_des)
            j, res.attempts = rewrap_attempts(
                w, j, lambda n: self._rewrap(n, aim), max_attempts=tc.retry.max_attempts
            )
        return j

    def _rewrap(self, n: int, aim: _Aim) -> None:
        """The user opens the hand (EMG), re-wraps it onto the same grasp (wrist unchanged) and closes it again
        by EMG to the same command; the controller's part of the trial ended with its close."""
        w = self.w
        w.open_hand()
        G2, R2 = w.follow_target(aim.G_mj, aim.R_H_des)
        info = wrap(
            w,
            aim.q_final_rad,
            G2,
            R2,
            w.plan.approach_mj,
            w.subject.wrap_speed_mps,
            clearance=clearance(n, w.cfg.trial.retry),
        )
        note_wrap(self.res, info)
        w.step_time(w.subject.reaction_s(w.rng_user))
        w.sim.close_fingers(int(aim.cmd.fingers_cmd), thumb="pinch")
        w.wait_fingers()

    def restart(self) -> bool:
        """Between two attempts: the user sees the attempt failed, the controller ends its run (the hand opens
        and the wrist goes home after its hold time, as the authors' controller does after its reset time), the
        user lifts the open hand ``retry.lift_m`` clear and takes it to the start of a new reach, drawn where the
        target is now (it may have been pushed or knocked over). Returns False when that is not possible (the
        controller is not idle in time, no reach is clear, the trial's time is up)."""
        w, ctl = self.w, self.ctl
        w.table_guard = False
        w.step_time(w.subject.reaction_s(w.rng_user))
        ctl.tick(w.t)
        t_limit = w.t + ctl.config.hold_s + ctl.config.release_s + 1.0
        while ctl.state is not ControllerState.IDLE:
            if w.t > min(t_limit, w.cfg.trial.max_trial_s):
                return False
            w.step_time(0.02)
            ctl.tick(w.t)
        w.wait_fingers()
        return w.new_reach()
