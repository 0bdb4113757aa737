"""The simulated user of one live trial: the user of ``byogg sim trials --method byogg`` with the controller
and the pipeline outside, in the live session.

The user is :class:`byogg.sim.trials.byogg_trial.ByoggTrial`'s, step by step and with the same random
streams (``(seed, subject, trial)``): after a reaction time they co-contract (the EMG source gives the samples
to the session); they feel whether the co-contraction reached the trigger (the study's co-contraction
detector, ``trial.cocontraction``, on their own samples: with the session's default trigger the two agree)
and retry after a pause if not; 0.15 s after the trigger they reach along the study's path, at the session
clock; the reach ends when the hand's wrist moves (the session's distance trigger), or the hand goes home
(the controller gave up); at the end of the path they edge closer for ``trial.byogg.max_wait_s``. Then they wrap
the hand around the target (:func:`byogg.sim.trials.wrap.wrap`) onto the selected grasp where it really is
(from the session's events: the reference's grasps, the candidate on the frame of the command and the true
camera pose of the reference frame; ``trial.byogg.user_corrects_depth`` as in the study) or, when the session
does not report its events, onto their own grasp (the SSC users' grasp of the intended part). The controller
closes the fingers; the user waits for them, and the judge lifts and holds. A further attempt (the study's
``"retrigger"``) starts once the controller released the hand and is idle again.

Times of the row are in the trial's simulated clock (``byogg.sim.trials.result``).
"""

from __future__ import annotations

import logging
import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from byogg.control.emg import CoContractionDetector
from byogg.live.sim.config import SimWorldConfig
from byogg.live.sim.paced import PacedWorld
from byogg.live.sim.senses import EmgStream, FrameLog, HandEntry, HandLog, SimObserver
from byogg.sim.judge import JudgeResult
from byogg.sim.trials import TrialResult, TrialSpec, seen_grasp_centre
from byogg.sim.trials.aim import grasp_in_mj
from byogg.sim.trials.attempts import note_wrap, run_attempts
from byogg.sim.trials.ssc_trial import ssc_target_rotation
from byogg.sim.trials.wrap import wrap
from byogg.sim.users import EmgSynth
from byogg.types import ControllerState

__all__ = ["LiveTrial", "UserSenses"]

log = logging.getLogger(__name__)

_FPS = 30.0  # the sampling of the user's reach path (the study's)


@dataclass
class UserSenses:
    """What the user perceives of the session: the hand's commands, the frames, the session's events; and
    where their EMG goes."""

    hand: HandLog
    emg: EmgStream
    frames: FrameLog
    events: SimObserver
    config: SimWorldConfig


class LiveTrial:
    """One trial of the live world: the user's attempts, the row of ``trials.csv``.

    Args:
        w: the trial's world (its clock started at the trial's start).
        spec: the trial.
        res: its row (filled in).
        senses: the user's view of the session.
    """

    def __init__(self, w: PacedWorld, spec: TrialSpec, res: TrialResult, senses: UserSenses) -> None:
        self.w, self.spec, self.res, self.s = w, spec, res, senses
        self.emg = EmgSynth(w.subject, w.rng_user, spec.session_index)
        self.detector = CoContractionDetector(w.cfg.trial.cocontraction)
        self.t_trigger = math.nan  # trial clock
        self.t_attempt_s = w.session_t  # session time of the current attempt's start (what follows is its)
        self.triggered = False
        self.unknown: set[str] = set()  # the row's columns the session did not let the user know

    def run(self) -> TrialResult:
        """Every attempt of the trial; returns the finished row."""
        return run_attempts(self.w, self.res, self.attempt, self.restart)

    # ---- one attempt
    def attempt(self, n: int) -> JudgeResult | str:
        """Attempt ``n``: the co-contraction, the reach, the wrap and the judge (or why the attempt ended before)."""
        if not self._trigger(n == 1):
            return "no_trigger"
        cmd = self._approach()
        if cmd is None:
            return self._approach_failure()
        assert cmd.command is not None
        self.res.wps_deg, self.res.wfe_deg = float(cmd.command.wps_deg), float(cmd.command.wfe_deg)
        self.res.fingers_cmd = int(cmd.command.fingers_cmd)
        return self._grasp(cmd)

    def _trigger(self, first: bool) -> bool:
        """Co-contractions until the user feels the trigger (a miss is repeated after a pause, 6 tries); the
        samples are those of the study's ``_trigger``, drawn in the same order."""
        w, res, emg, stream = self.w, self.res, self.emg, self.s.emg
        self.t_attempt_s = w.session_t
        w.step_time(w.subject.reaction_s(w.rng_user))
        t_first = None
        fired = False

        def sample(a_open: float, a_close: float) -> None:
            nonlocal fired
            e_o, e_c = emg.sample(a_open, a_close)
            stream.push(w.session_t, e_o, e_c)
            fired = self.detector.update(w.t, e_o, e_c) or fired
            w.step_time(stream.dt_s)

        stream.manual = True
        try:
            for _try in range(6):
                acts, _leak = emg.cocontraction()
                for a in acts:
                    if t_first is None:
                        t_first = w.t
                    sample(float(a[0]), float(a[1]))
                    if fired:
                        break
                if fired:
                    break
                pause_s = float(w.rng_user.uniform(0.6, 1.2))  # the user notices nothing happened and retries
                for _ in range(int(round(pause_s / stream.dt_s))):
                    sample(0.0, 0.0)
        finally:
            stream.manual = False
        if first:
            res.t_first_emg_s = float(t_first) if t_first is not None else math.nan
        self.triggered = fired
        if not fired:
            if first:
                res.start_s = res.t_first_emg_s
            return False
        self.t_trigger = w.t
        if first:
            res.t_trigger_s = res.start_s = float(self.t_trigger)
        return True

    def _wrist_command(self) -> HandEntry | None:
        return self.s.hand.first("send", self.t_attempt_s)

    def _went_home(self) -> HandEntry | None:
        return self.s.hand.first("go_home", self.t_attempt_s)

    def _approach(self) -> HandEntry | None:
        """The reach until the hand's wrist moves (the distance trigger) or the hand goes home; at the end of the
        path the user edges closer. Returns the wrist command, or None."""
        w, tc = self.w, self.w.cfg.trial
        frames0 = self.s.frames.count
        w.step_time(0.15)  # the user starts moving

        def over(_k: int) -> bool:
            return self._wrist_command() is not None or self._went_home() is not None

        if w.follow_path(w.forearm_path, _FPS, over) is None and not over(0):
            last = w.forearm_path[-1]
            n_hold = int(round(tc.byogg.max_wait_s * _FPS))
            u = np.asarray(w.plan.approach_mj, dtype=np.float64)
            hold = np.array([last] * n_hold)
            for k in range(n_hold):
                hold[k][:3, 3] += tc.byogg.creep_m * (k + 1) / n_hold * u / max(np.linalg.norm(u), 1e-9)
            w.follow_path(hold, _FPS, lambda k: over(k) or w.sim.contact_force_other() > tc.user.stop_force_n)
        self.res.n_frames = int(self.s.frames.count - frames0)
        self.res.approach_s = float(w.t - self.t_trigger)
        self._note_reference()
        return self._wrist_command()

    def _note_reference(self) -> None:
        ref = self.s.events.reference_since(self.t_attempt_s)
        if ref is None:
            self.unknown |= {"n_grasps", "cloud_samples", "searches"}
            return
        self.unknown -= {"n_grasps", "cloud_samples", "searches"}
        self.res.n_grasps = len(ref.grasps)
        self.res.cloud_samples = int(ref.grasp_attempts)
        self.res.searches = int(ref.searches)

    def _approach_failure(self) -> str:
        ref = self.s.events.reference_since(self.t_attempt_s)
        if ref is not None and not len(ref.grasps):
            return "no_grasps"
        if self._went_home() is not None:
            return "approach: the hand went home"
        return "approach: no distance trigger"

    def _aim(self, cmd: HandEntry) -> tuple[np.ndarray, np.ndarray]:
        """Where the user wraps the hand: ``(G_mj (3,), R_H_des (3, 3))``, the selected grasp where it really is,
        or (the session's events unknown) the user's own grasp of the target's intended part."""
        w, ev = self.w, self.s.events
        ref = ev.reference_since(self.t_attempt_s)
        k = ev.candidate(self.t_attempt_s, cmd.t_s)
        T_mj_ref = self.s.frames.pose_at(ref.frame.timestamp_s) if ref is not None else None
        if ref is None or k is None or T_mj_ref is None or not 0 <= k < len(ref.grasps):
            self.unknown.add("aim_shift_m")
            return np.asarray(w.plan.aim_mj, dtype=np.float64), ssc_target_rotation(w)
        self.unknown.discard("aim_shift_m")
        g = ref.grasps_in_reference()[k]
        G_mj, R_H_des = grasp_in_mj(g, T_mj_ref)
        if w.cfg.trial.byogg.user_corrects_depth:
            c_ref, self.res.aim_shift_m = seen_grasp_centre(g, ref.frame.depth_sensor_m, ref.depth)
            if self.res.aim_shift_m != 0.0:
                G_mj = T_mj_ref[:3, :3] @ c_ref + T_mj_ref[:3, 3]
        return G_mj, R_H_des

    def _grasp(self, cmd: HandEntry) -> JudgeResult | str:
        """The wrap while the controller runs its timers, its close, the judge."""
        w, tc, hand = self.w, self.w.cfg.trial, self.s.hand
        w.step_time(w.subject.reaction_s(w.rng_user))
        assert cmd.command is not None
        q_final = w.sim.wrist_targets_rad(cmd.command)
        G_mj, R_H_des = self._aim(cmd)
        w.heavy()  # the wrap's planning
        info = wrap(w, q_final, G_mj, R_H_des, w.plan.approach_mj, w.subject.wrap_speed_mps)
        note_wrap(self.res, info)
        log.debug("trial %d: wrap at t=%.3f s onto the %s grasp: %s", self.spec.trial, w.t,
                  "user's own" if "aim_shift_m" in self.unknown else "selected", info)
        while (closed := hand.first("close_fingers", cmd.t_s)) is None:
            if hand.first("go_home", cmd.t_s) is not None:
                return "grasp: the hand went home before closing"
            w.step_time(0.01)
            if w.t > tc.max_trial_s:
                return "timeout"
        w.wait_fingers()
        w.step_time(w.subject.reaction_s(w.rng_user))  # the user sees the hand closed
        j = w.judge()
        log.debug("trial %d: closed at t=%.3f s, judged %s", self.spec.trial, closed.t_s - w.session_t + w.t, j)
        if hand.first("go_home", closed.t_s) is not None:
            log.warning(
                "trial %d: the controller released the hand during the judge (its hold_s is shorter than the "
                "judge's %.1f s lift and hold after the close)",
                self.spec.trial,
                tc.judge.lift_s + tc.judge.hold_s,
            )
        return j

    # ---- between attempts
    def restart(self) -> bool:
        """Between two attempts: the user waits for the controller to release the hand and be idle, then lifts
        the open hand and takes it to the start of a new reach (:meth:`World.new_reach`). False: not possible."""
        w = self.w
        w.table_guard = False
        w.step_time(w.subject.reaction_s(w.rng_user))
        if not self.wait_controller(lambda: w.t > w.cfg.trial.max_trial_s):
            return False
        w.wait_fingers()
        return w.new_reach()

    def controller_done(self) -> bool:
        """Whether the controller is done with the current attempt: the hand home and the controller idle (as
        the session's events say; without them: ``release_wait_s`` after the hand went home, or
        ``controller_wait_s`` after a trigger the controller never answered)."""
        if not self.triggered:
            return True
        now, hand, cfg = self.w.session_t, self.s.hand, self.s.config
        last = hand.last()
        home = self._went_home()
        at_home = home is not None and last is not None and last.op == "go_home"
        if self.s.events.attached:  # idle again after the hand went home, or never left idle
            ev = self.s.events
            return ev.state() is ControllerState.IDLE and (at_home or not ev.changed_since(self.t_attempt_s))
        if at_home:
            assert home is not None
            return now >= home.t_s + cfg.release_wait_s
        return not hand.since(self.t_attempt_s) and now >= self.t_attempt_s + cfg.controller_wait_s

    def wait_controller(self, give_up: Callable[[], bool]) -> bool:
        """Hold still until :meth:`controller_done` (True) or ``give_up()`` (False)."""
        while not self.controller_done():
            if give_up():
                return False
            self.w.step_time(0.02)
        return True
