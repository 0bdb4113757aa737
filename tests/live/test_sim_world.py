"""The sim camera, EMG source and hand sharing one world, driven by a small loop of the test's own on a fake
session clock (a fake controller: trigger on a co-contraction, a fixed wrist command, close, home)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from byogg.control.emg import CoContractionDetector
from byogg.errors import ConfigError, DeviceNotConnectedError, InputError
from byogg.eval.trials import read_trials
from byogg.geometry.camera import HANNES_640x480
from byogg.hw.base import PROSTHESIS, Prosthesis
from byogg.hw.sources import CAMERA, EMG, CameraSource, EmgSource
from byogg.io.trials_csv import read_csv_table
from byogg.live.sim import SimRig, SimWorldConfig, live_study, open_worlds, sim_components
from byogg.sim.trials.world import World
from byogg.sim.users import EmgSynth
from byogg.types import HandCommand

FPS = 30.0
ONE_SUBJECT = ("study.subjects=1", "study.trials_per_object=1")


class FakeClock:
    """A session clock the test moves by hand."""

    def __init__(self, t_s: float = 1000.0) -> None:
        self.t = t_s

    def __call__(self) -> float:
        return self.t


def config(**kw) -> SimWorldConfig:
    kw.setdefault("trials", 1)
    kw.setdefault("overrides", ONE_SUBJECT)
    return SimWorldConfig(**kw)


WRIST = HandCommand(wps_deg=-20.0, wfe_deg=0.0, fingers=0.6, wps_cmd=-20, wfe_cmd=50, fingers_cmd=60)


class FakeController:
    """Trigger on a co-contraction; 1.5 s later a fixed wrist command, 2 s later close, 5.3 s later home, 1 s later
    idle again."""

    def __init__(self, hand) -> None:
        self.hand, self.state, self.t = hand, "idle", 0.0
        self.detector = CoContractionDetector()
        self.triggers: list[float] = []

    def step(self, now: float, samples) -> None:
        for s in samples:
            if self.detector.update(s.t_s, s.open, s.close) and self.state == "idle":
                self.state, self.t = "approach", s.t_s
                self.triggers.append(s.t_s)
        waits = {"approach": 1.5, "grasp": 2.0, "hold": 5.3, "release": 1.0}
        if self.state in waits and now - self.t >= waits[self.state]:
            nxt = {"approach": "grasp", "grasp": "hold", "hold": "release", "release": "idle"}[self.state]
            if nxt == "grasp":
                self.hand.send(WRIST)
            elif nxt == "hold":
                self.hand.close_fingers(60, thumb="pinch")
            elif nxt == "release":
                self.hand.go_home()
            self.state, self.t = nxt, now


def run_loop(rig: SimRig, clock: FakeClock, *, max_s: float, controller=True):
    """Open the rig's components and run the loop at 30 fps of the fake clock until the world is exhausted or
    ``max_s`` passed; returns (camera, emg, hand, frames, samples), still open."""
    cam, emg, hand = sim_components(rig)
    cam.open(clock)
    emg.open(clock)
    hand.connect()
    ctl = FakeController(hand) if controller else None
    frames, samples = [], []
    t_end = clock.t + max_s
    while not cam.exhausted and clock.t < t_end:
        clock.t += 1.0 / FPS
        f = cam.read(0.5)
        assert f is not None
        frames.append(f)
        new = emg.read()
        samples += new
        if ctl is not None:
            ctl.step(clock.t, new)
    return cam, emg, hand, frames, samples


def close_all(*parts) -> None:
    for p in parts:
        p.close()


def test_the_components_satisfy_the_protocols_and_are_registered():
    cam, emg, hand = CAMERA.create("sim"), EMG.create("sim"), PROSTHESIS.create("sim")
    assert isinstance(cam, CameraSource) and isinstance(emg, EmgSource) and isinstance(hand, Prosthesis)
    assert cam.intrinsics == HANNES_640x480.scaled(320, 240)
    assert cam.fps == 30.0 and cam.dropped == 0 and not cam.exhausted
    with pytest.raises(DeviceNotConnectedError):
        cam.read(0.0)
    with pytest.raises(DeviceNotConnectedError):
        emg.read()
    with pytest.raises(DeviceNotConnectedError):
        hand.go_home()


def test_config_rules():
    with pytest.raises(ConfigError, match="size_wh"):
        SimWorldConfig(size_wh=(8, 8))
    with pytest.raises(ConfigError, match="trials"):
        SimWorldConfig(trials=-1)
    with pytest.raises(ConfigError, match="study.method"):
        live_study(SimWorldConfig(overrides=("study.method=cc-ssc",)))
    with pytest.raises(ConfigError, match="rewrap"):
        live_study(SimWorldConfig(overrides=("trial.retry.byogg=rewrap",)))
    with pytest.raises(ConfigError, match="at most the study's 5 trials"):
        SimRig(config(trials=6))
    assert live_study(SimWorldConfig(size_wh=(640, 480))).trial.camera == HANNES_640x480


def test_frames_render_with_the_intrinsics_at_read_time_and_count_the_dropped_ones():
    clock = FakeClock()
    rig = SimRig(config())
    cam, emg, hand = sim_components(rig)
    cam.open(clock)
    try:
        K = HANNES_640x480.scaled(320, 240)
        frames = []
        for _ in range(10):
            clock.t += 1.0 / FPS
            f = cam.read(0.5)
            frames.append(f)
            assert f.intrinsics == K and f.image_rgb_u8.shape == (240, 320, 3)
            assert f.depth_sensor_m.shape == (240, 320) and (f.depth_sensor_m > 0).mean() > 0.5
            assert clock.t - 0.003 < f.timestamp_s <= clock.t  # rendered now (the world within a physics step)
            assert clock.t - 0.003 < rig.world.session_t <= clock.t + 1e-9  # never ahead of the session clock
        t = [f.timestamp_s for f in frames]
        assert np.all(np.diff(t) > 0) and [f.index for f in frames] == list(range(1, 11))
        assert cam.dropped == 0
        assert cam.read(0.01) is None  # no new frame slot on a clock that stands still
        clock.t += 4.0 / FPS  # the loop was late: three slots missed
        f = cam.read(0.5)
        assert f.index == 14 and cam.dropped == 3
        assert f.image_rgb_u8.std() > 5  # a scene, not a blank image
    finally:
        close_all(cam, emg, hand)
    assert rig.closed


def test_the_emg_cocontracts_when_the_user_model_says():
    """The live EMG is the study's: after the subject's reaction time their co-contraction, sample for sample
    (the same synthesiser on the same random stream), and rest samples before it."""
    clock = FakeClock()
    rig = SimRig(config())
    cam, emg, hand, _frames, samples = run_loop(rig, clock, max_s=3.0, controller=False)
    w = rig.world
    spec = rig.specs[0]
    t_start = w.session_origin_s + (w.t0_phys - w.phys_origin_s)  # the session time of the trial's start
    close_all(cam, emg, hand)
    study_world = World(spec, rig.study, record=False)  # the study's world of the same trial: its user's stream
    try:
        reaction_s = study_world.subject.reaction_s(study_world.rng_user)
        synth = EmgSynth(study_world.subject, study_world.rng_user, spec.session_index)
        acts, _leak = synth.cocontraction()
        expected = [synth.sample(float(a[0]), float(a[1])) for a in acts[:20]]
    finally:
        study_world.close()
    values = [(s.open, s.close) for s in samples]
    k = values.index(expected[0])
    assert values[k : k + 20] == expected
    dt = 0.002  # the world's physics step: the reaction time is stepped
    assert samples[k].t_s - t_start == pytest.approx(round(reaction_s / dt) * dt, abs=1e-6)
    rest = [max(s.open, s.close) for s in samples[:k]]
    assert len(rest) >= 10 and max(rest) < 1.0  # baseline noise before (the user's reaction time at least)
    assert max(min(o, c) for o, c in values[k : k + len(acts)]) > 2.5  # both channels over the trigger
    times = [s.t_s for s in samples]
    assert np.all(np.diff(times) >= 0) and np.median(np.diff(times)) == pytest.approx(0.01, abs=1e-6)


def test_commands_move_the_simulated_hand_within_the_limits():
    clock = FakeClock()
    rig = SimRig(config())
    cam, emg, hand = sim_components(rig)
    cam.open(clock)  # the EMG is never read: the user waits at rest, the test has the hand to itself
    hand.connect()
    try:
        sim = rig.world.sim

        def run(seconds: float) -> None:
            for _ in range(int(seconds * FPS)):
                clock.t += 1.0 / FPS
                cam.read(0.5)

        q0 = sim.wrist_q()
        hand.send(HandCommand(wps_deg=-40.0, wfe_deg=15.0, fingers=0.0, wps_cmd=-40, wfe_cmd=65, fingers_cmd=0))
        run(1.5)
        np.testing.assert_allclose(np.degrees(sim.wrist_q()), [-40.0, 15.0], atol=1.5)
        assert np.abs(sim.wrist_q() - q0).max() > np.radians(10)
        finger0 = sim.finger_q()
        hand.close_fingers(60, thumb="pinch")
        run(1.0)
        assert sim.finger_q() > finger0 + 0.3 and sim.thumb == "pinch"
        hand.send(HandCommand(wps_deg=-500.0, wfe_deg=500.0, fingers=0.0, wps_cmd=-500, wfe_cmd=500, fingers_cmd=0))
        run(2.0)
        assert hand.records[-1].clamped and hand.records[-1].state.wps_cmd == -100
        lo, hi = np.radians(rig.hand_model.config.wps_limits_deg), np.radians(rig.hand_model.config.wfe_limits_deg)
        q = sim.wrist_q()
        assert lo[0] - 1e-3 <= q[0] <= lo[1] + 1e-3 and hi[0] - 1e-3 <= q[1] <= hi[1] + 1e-3
        n = len(hand.records)
        with pytest.raises(InputError, match="finite"):
            hand.send(HandCommand(wps_deg=math.nan, wfe_deg=0.0, fingers=0.0, wps_cmd=0, wfe_cmd=50, fingers_cmd=0))
        with pytest.raises(InputError, match="thumb"):
            hand.close_fingers(50, thumb="fist")
        assert len(hand.records) == n and sim.thumb == "pinch"  # refused before anything moved
        hand.go_home()
        run(3.0)
        home = rig.hand_model.config
        np.testing.assert_allclose(np.degrees(sim.wrist_q()), [home.home_wps_deg, home.home_wfe_deg], atol=1.5)
        assert sim.finger_q() < finger0 + 0.05
        assert [r.op for r in hand.records][:3] == ["connect", "send", "close_fingers"]
    finally:
        close_all(cam, hand)


def test_a_trial_is_judged_and_its_row_written(tmp_path):
    clock = FakeClock()
    out = tmp_path / "trials.csv"
    rig = SimRig(config(trials_csv=str(out)))
    cam, emg, hand, frames, _samples = run_loop(rig, clock, max_s=40.0)
    try:
        assert cam.exhausted and emg.exhausted and hand.exhausted  # every trial done: the session should stop
        assert [r.op for r in hand.records] == ["connect", "send", "close_fingers", "go_home"]
        (row,) = rig.rows
        assert row.failure_reason == "" or row.failure_reason.startswith("judge:")  # it reached the judge
        assert math.isfinite(row.lift_m) and row.attempts == 1 and row.n_frames > 10
        assert row.start_s == row.t_trigger_s > 0 and row.stop_s > row.start_s
        (trial,) = read_trials(out)
        assert trial.method_column == "byogg" and trial.subject == "S1"
        header, (values,) = read_csv_table(out)
        cells = dict(zip(header, values, strict=True))
        for unknown in ("depth", "grasps", "odometry", "n_grasps", "cloud_samples", "searches", "aim_shift_m"):
            assert cells[unknown] == "", unknown  # without the session's events the user cannot know them
        assert cells["wrap_stop"] in ("", "turn", "in") and cells["wps_deg"] != ""
        assert len(frames) > 300
        for _ in range(5):  # after the end no frame and no sample (the end of a recording); the hand goes on
            clock.t += 1.0 / FPS
            assert cam.read(0.5) is None and emg.read() == []
    finally:
        close_all(cam, emg, hand)


def test_two_rigs_are_independent():
    clocks = FakeClock(10.0), FakeClock(5000.0)
    rigs = SimRig(config(overrides=(*ONE_SUBJECT, "study.seed=1"))), SimRig(config(overrides=(*ONE_SUBJECT, "study.seed=2")))
    parts = [sim_components(r) for r in rigs]
    for (cam, emg, hand), clock in zip(parts, clocks, strict=True):
        cam.open(clock)
        emg.open(clock)
        hand.connect()
    first = []
    for _ in range(5):
        for (cam, emg, _hand), clock in zip(parts, clocks, strict=True):
            clock.t += 1.0 / FPS
            first.append(cam.read(0.5))
            emg.read()
    a, b = first[-2], first[-1]
    assert rigs[0].world is not rigs[1].world and not np.array_equal(a.image_rgb_u8, b.image_rgb_u8)
    assert abs(a.timestamp_s - clocks[0].t) < 0.003 and abs(b.timestamp_s - clocks[1].t) < 0.003
    parts[1][2].send(WRIST)  # one rig's hand moves, the other's does not
    close_all(*parts[0])
    assert rigs[0].closed and not rigs[1].closed
    for _ in range(20):
        clocks[1].t += 1.0 / FPS
        assert parts[1][0].read(0.5) is not None
    assert np.abs(rigs[1].world.sim.wrist_q()[0] - rigs[1].world.q_home[0]) > np.radians(5)
    close_all(*parts[1])
    with pytest.raises(ConfigError, match="closed"):
        parts[1][0].open(clocks[1])


def test_worlds_shared_by_name_are_created_on_the_first_open_and_gone_after_the_last_close():
    clock = FakeClock()
    a = [reg.create("sim", world="a", trials=1, overrides=ONE_SUBJECT) for reg in (CAMERA, EMG, PROSTHESIS)]
    b_cam = CAMERA.create("sim", world="b", trials=1, overrides=ONE_SUBJECT)
    a[0].open(clock)
    a[1].open(clock)
    a[2].connect()
    b_cam.open(clock)
    try:
        assert open_worlds() == ["a", "b"]
        assert a[0].rig is a[1].rig is a[2].rig and a[0].rig is not b_cam.rig
        assert a[0].observer is a[0].rig.observer
        other = EMG.create("sim", world="a", trials=2, overrides=ONE_SUBJECT)
        with pytest.raises(ConfigError, match=r"world 'a'.*trials"):
            other.open(clock)
        clock.t += 1.0 / FPS
        assert a[0].read(0.5) is not None and b_cam.read(0.5) is not None
        with pytest.raises(ConfigError, match="share the session clock"):
            EMG.create("sim", world="b", trials=1, overrides=ONE_SUBJECT).open(FakeClock(0.0))
    finally:
        close_all(*a, b_cam)
    assert open_worlds() == []


def test_a_hand_alone_takes_commands_before_any_world_exists():
    """A driver connected before the camera opened (no scene yet): commands are checked and recorded."""
    with PROSTHESIS.create("sim") as hand:
        assert hand.is_connected and open_worlds() == ["sim"] and hand.rig.world is None
        hand.send(HandCommand(wps_deg=10.0, wfe_deg=0.0, fingers=0.5, wps_cmd=10, wfe_cmd=50, fingers_cmd=30))
        hand.close_fingers(40)
        with pytest.raises(InputError):
            hand.close_fingers(float("inf"))
    assert not hand.is_connected and open_worlds() == []
    assert [r.op for r in hand.records] == ["connect", "send", "close_fingers", "go_home", "close"]
