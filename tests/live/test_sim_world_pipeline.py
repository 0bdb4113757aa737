"""The sim world closed around byogg's real pipeline and controller, in a small synchronous loop of the test's
own on a fake session clock (perception takes no session time), with the session's events going to the
world's observer: the user wraps onto the selected grasp, and the trial ends as the study's does."""

from __future__ import annotations

import math

import pytest

from byogg.control import Controller, ControllerConfig, RequestGrasps
from byogg.control.emg import CoContractionDetector
from byogg.live.events import FrameProcessed, ReferenceReady, SessionStarted, Transition
from byogg.live.sim import SimRig, SimWorldConfig, sim_components
from byogg.sim.trials import run_trial
from byogg.sim.trials.components import build_pipeline
from byogg.types import ControllerState

FPS = 30.0


class FakeClock:
    def __init__(self, t_s: float = 50.0) -> None:
        self.t = t_s

    def __call__(self) -> float:
        return self.t


class SyncLoop:
    """One frame per tick: EMG into the controller, the reference at the trigger, tracking and selection, the
    distance trigger, the controller's timers; every event to the observer (as the live loop reports them)."""

    def __init__(self, rig: SimRig, clock: FakeClock, *, observe: bool) -> None:
        tc = rig.study.trial
        self.rig, self.clock = rig, clock
        self.cam, self.emg, self.hand = sim_components(rig)
        self.pipe = build_pipeline(rig.study)
        self.requested: list[RequestGrasps] = []
        cfg = ControllerConfig(t_grasp_s=tc.byogg.t_grasp_s, hold_s=tc.judge.lift_s + tc.judge.hold_s + 2.5,
                               thumb_preshape="pinch")
        self.ctl = Controller(self.hand, cfg, trigger=CoContractionDetector(tc.cocontraction),
                              on_action=lambda a: self.requested.append(a) if isinstance(a, RequestGrasps) else None)
        self.observer = rig.observer if observe else None
        self.attempt = 0
        self._seen = 0

    def emit(self, event) -> None:
        if self.observer is not None:
            self.observer.handle(event)

    def open(self) -> None:
        self.cam.open(self.clock)
        self.emg.open(self.clock)
        self.hand.connect()
        K = self.cam.intrinsics
        comps = {"camera": "sim", "emg": "sim", "hand": "sim", "depth": "sensor", "grasps": "antipodal",
                 "odometry": "anchored"}
        self.emit(SessionStarted(self.clock(), comps, {}, K.K_px, K.size_wh, self.cam.fps))

    def tick(self) -> None:
        self.clock.t += 1.0 / FPS
        now = self.clock.t
        frame = self.cam.read(0.5)
        for s in self.emg.read():
            self.ctl.update_emg(s.t_s, s.open, s.close)
        if self.requested:  # the trigger: this frame is F0
            self.requested.clear()
            self.attempt += 1
            self.pipe.reset()
            ref = self.pipe.on_trigger(frame)
            self.emit(ReferenceReady(now, self.attempt, ref, 0.0))
            if len(ref.grasps) or not self.pipe.awaiting_grasps:
                self.ctl.grasps_ready(now, len(ref.grasps))
        elif self.ctl.state is ControllerState.APPROACH:
            step = self.pipe.track(frame)
            if step.new_reference:
                self.emit(ReferenceReady(now, self.attempt, self.pipe.reference, 0.0))
                self.ctl.grasps_ready(now, len(self.pipe.reference.grasps))
            self.ctl.tracking(now, step.odometry.tracking_ok)
            sel = step.selection
            if self.ctl.state is ControllerState.APPROACH and sel.triggered and sel.index is not None:
                cmd, _ = self.pipe.map_grasp(sel.index, step.odometry.T_world_cam)
                self.ctl.distance_reached(now, cmd)
            self.emit(FrameProcessed(frame, now, now, self.ctl.state, self.attempt, candidate=sel.index))
        self.ctl.tick(now)
        for tr in self.ctl.transitions[self._seen :]:
            self.emit(Transition(tr.t_s, tr.event.value, tr.from_state, tr.to_state))
        self._seen = len(self.ctl.transitions)

    def close(self) -> None:
        for p in (self.cam, self.emg, self.hand):
            p.close()


def _run(observe: bool):
    # the renderer's float depth, as the study sees it (depth_mm=False), so the trial is the study's
    rig = SimRig(SimWorldConfig(trials=1, overrides=("study.subjects=1", "study.trials_per_object=1"), depth_mm=False))
    loop = SyncLoop(rig, FakeClock(), observe=observe)
    loop.open()
    try:
        for _ in range(int(60 * FPS)):
            if rig.exhausted:
                break
            loop.tick()
    finally:
        loop.close()
    assert rig.exhausted
    return rig


@pytest.mark.slow
def test_the_user_wraps_onto_the_selected_grasp_and_the_trial_ends_as_the_studys():
    rig = _run(observe=True)
    (row,) = rig.rows
    (cells,) = rig.table()
    study_row = run_trial(rig.specs[0], rig.study)  # the same trial in `byogg sim trials`
    # the same outcome; not the same attempts: the frames differ by a few ms of physics, and the grasps with them
    assert row.outcome == study_row.outcome == "success", (row.failure_reason, study_row.failure_reason)
    assert row.attempts <= 2 and 3.0 < row.total_time_s < 25.0
    assert row.n_grasps > 0 and row.cloud_samples >= 1 and math.isfinite(row.aim_shift_m)  # seen in the events
    assert cells["depth"] == "sensor" and cells["grasps"] == "antipodal" and cells["aim_shift_m"] != ""
    assert row.grasp_error_m < 0.03  # the wrap brought the hand onto the selected grasp


@pytest.mark.slow
def test_without_the_sessions_events_the_user_wraps_onto_their_own_grasp():
    rig = _run(observe=False)
    (row,) = rig.rows
    (cells,) = rig.table()
    assert row.failure_reason == "" or row.failure_reason.startswith("judge:")
    assert cells["aim_shift_m"] == "" and cells["n_grasps"] == "" and cells["depth"] == ""
