"""Fault injection, one test per fault: each ends in the safe state (hand home, controller out of the attempt,
the reason emitted) within one tick plus the fault's watchdog time, on the session clock (virtual time)."""

from __future__ import annotations

import os
import signal
import threading

import pytest
from fakes import FakeCamera, FakeEmg, TestClock, cocontraction_at, drive, make_loop

from byogg.errors import ByoggError, InputError
from byogg.hw.simulated import SimulatedProsthesis
from byogg.live.config import LiveSettings
from byogg.live.events import AttemptEnded, CommandSent, SafeState, SessionEnded, Transition
from byogg.live.session import _signals, _teardown
from byogg.types import ControllerState, HandCommand

FPS = 30.0
TICK_S = 2.0 / FPS + 1e-9  # the longest tick: a frame every 1/30 s, at most 2/fps without frames


class FailingHand(SimulatedProsthesis):
    """A simulated hand whose ``fail_ops`` raise (an OSError, as a serial port does)."""

    def __init__(self, clock, fail_ops=(), fail_home=False):  # noqa: ANN001
        super().__init__(clock=clock)
        self.fail_ops, self.fail_home = set(fail_ops), fail_home
        self.home_calls = 0

    def send(self, cmd, *, fingers=False):  # noqa: ANN001
        if "send" in self.fail_ops:
            raise OSError(5, "Input/output error")
        super().send(cmd, fingers=fingers)

    def go_home(self):
        self.home_calls += 1
        if self.fail_home:
            raise OSError(5, "Input/output error")
        super().go_home()


def _safe(rec, reason):
    found = [s for s in rec.of(SafeState) if s.reason == reason]
    assert found, f"no SafeState({reason}); got {[s.reason for s in rec.of(SafeState)]}"
    return found[0]


def _assert_safe_after(loop, rec, state: SafeState):
    """Hand home at the safe state, the controller out of the attempt, no wrist/finger command after it."""
    assert state.t_s - state.detected_s <= TICK_S
    hand = loop.guard.driver
    if isinstance(hand, SimulatedProsthesis):
        homes = [r for r in hand.records if r.op == "go_home" and r.t_s <= state.t_s]
        assert homes and homes[-1].t_s >= state.detected_s
    i = rec.events.index(state)
    moves = [e for e in rec.events[:i] if isinstance(e, Transition)]
    assert not moves or moves[-1].to_state in (ControllerState.RELEASE, ControllerState.IDLE)  # at the safe state
    assert loop.ctl.state in (ControllerState.RELEASE, ControllerState.IDLE)
    after = [c for c in rec.of(CommandSent) if c.t_s > state.t_s and c.op != "go_home"]
    if after:  # only a later attempt commands again: each such command comes after a new trigger
        triggers = [e.t_s for e in rec.events[i:] if isinstance(e, Transition) and e.event == "trigger"]
        assert triggers and all(c.t_s >= triggers[0] for c in after)


def _mid_approach(clock, **kw):
    """A loop whose attempt 1 triggers at 0.5 s and whose attempt 2 may trigger at 4 s."""
    t0 = clock()
    kw.setdefault("emg", FakeEmg(clock, cocontraction_at(t0 + 0.5, t0 + 4.0)))
    return make_loop(clock, **kw)


def test_camera_stall():
    clock = TestClock()
    t0 = clock()
    loop, rec = _mid_approach(clock, camera=FakeCamera(clock, stalls=((t0 + 0.7, t0 + 2.0),)))
    drive(loop, t0 + 8.0)
    loop.finish()
    st = _safe(rec, "camera_stall")
    last_frame = t0 + (int(0.7 * FPS) - 1) / FPS
    assert st.detected_s <= last_frame + loop.settings.camera_stall_s + TICK_S
    _assert_safe_after(loop, rec, st)
    a1, a2 = rec.of(AttemptEnded)
    assert a1.result.status == "aborted" and a2.result.status == "grasped"  # the camera came back: control too


def test_emg_lost():
    clock = TestClock()
    t0 = clock()
    loop, rec = _mid_approach(clock, emg=FakeEmg(clock, cocontraction_at(t0 + 0.5, t0 + 4.0, t0 + 6.0),
                                                 silences=((t0 + 0.7, t0 + 5.0),)))
    drive(loop, t0 + 10.0)
    loop.finish()
    st = _safe(rec, "emg_lost")
    assert st.detected_s <= t0 + 0.7 + loop.settings.emg_lost_s + TICK_S
    _assert_safe_after(loop, rec, st)
    statuses = [a.result.status for a in rec.of(AttemptEnded)]
    assert statuses == ["aborted", "grasped"]  # the 4 s trigger fell in the silence; the 6 s one counts


@pytest.mark.parametrize("which", ["camera", "emg"])
def test_a_source_that_raises_ends_the_session(which):
    clock = TestClock()
    t0 = clock()
    kw = {"camera": FakeCamera(clock, raise_at_s=t0 + 0.8)} if which == "camera" else {
        "emg": FakeEmg(clock, cocontraction_at(t0 + 0.5), raise_at_s=t0 + 0.8)}
    loop, rec = _mid_approach(clock, **kw)
    assert not drive(loop, t0 + 5.0)
    loop.finish()
    st = _safe(rec, f"{which}_error")
    assert st.detected_s <= t0 + 0.8 + TICK_S
    _assert_safe_after(loop, rec, st)
    assert loop.exit_code == 1 and rec.of(SessionEnded)


def test_worker_exception_a_byogg_error_keeps_the_session():
    clock = TestClock()
    t0 = clock()
    loop, rec = _mid_approach(clock)
    loop.pipeline.depth.fail_with = InputError("depth: the network returned NaN")
    drive(loop, t0 + 2.0)
    st = _safe(rec, "worker_error")
    assert "NaN" in st.detail
    _assert_safe_after(loop, rec, st)
    loop.pipeline.depth.fail_with = None
    drive(loop, t0 + 8.0)
    loop.finish()
    assert [a.result.status for a in rec.of(AttemptEnded)] == ["aborted", "grasped"]
    assert loop.exit_code == 0


def test_worker_exception_a_bug_ends_the_session_after_the_safe_state():
    clock = TestClock()
    t0 = clock()
    loop, rec = _mid_approach(clock)
    loop.pipeline.odometry.fail_at, loop.pipeline.odometry.fail_with = 20, ZeroDivisionError("division by zero")
    assert not drive(loop, t0 + 5.0)
    loop.finish()
    st = _safe(rec, "worker_error")
    _assert_safe_after(loop, rec, st)
    assert isinstance(loop.error, ZeroDivisionError) and loop.exit_code == 1


def test_worker_hang_times_out_and_a_new_worker_takes_over():
    clock = TestClock()
    t0 = clock()
    loop, rec = _mid_approach(clock, settings=LiveSettings(worker_timeout_s=0.3))
    odo = loop.pipeline.odometry
    odo.hang_at = 20
    first_worker = loop.worker
    try:
        drive(loop, t0 + 3.0, settle_s=0.005)
        st = _safe(rec, "worker_timeout")
        t_hang = t0 + 20 / FPS  # the step job of frame 20 started when that frame came
        assert t_hang + 0.3 < st.detected_s <= t_hang + 0.3 + TICK_S
        _assert_safe_after(loop, rec, st)
        assert loop.worker is not first_worker
        drive(loop, t0 + 9.0, settle_s=0.5)
        assert loop.pipeline.odometry is not odo  # the new worker built its own pipeline
        loop.finish()
        assert [a.result.status for a in rec.of(AttemptEnded)] == ["aborted", "grasped"]
    finally:
        odo.hang.set()  # the abandoned thread ends


def test_worker_hang_and_no_new_pipeline_ends_the_session():
    clock = TestClock()
    t0 = clock()

    def broken():
        raise InputError("weights: file not found")

    loop, rec = _mid_approach(clock, settings=LiveSettings(worker_timeout_s=0.3), pipeline_factory=broken)
    odo = loop.pipeline.odometry
    odo.hang_at = 20
    try:
        assert not drive(loop, t0 + 5.0, settle_s=0.005)
        loop.finish()
        reasons = [s.reason for s in rec.of(SafeState)]
        assert reasons[:2] == ["worker_timeout", "worker_error"] and loop.exit_code == 1
        assert "weights: file not found" in rec.of(SafeState)[1].detail
    finally:
        odo.hang.set()


@pytest.mark.parametrize("home_fails", [False, True])
def test_hand_driver_exception_homes_once_and_ends(home_fails):
    clock = TestClock()
    t0 = clock()
    hand = FailingHand(clock, fail_ops={"send"}, fail_home=False)
    loop, rec = _mid_approach(clock, hand=hand)
    hand.fail_home = home_fails
    homes_before = hand.home_calls
    assert not drive(loop, t0 + 5.0)
    loop.finish()
    st = _safe(rec, "hand_error")
    assert "Input/output error" in st.detail
    assert st.t_s - st.detected_s <= TICK_S
    assert hand.home_calls - homes_before == 1  # go_home tried once on the untrusted driver, not more
    assert hand.is_home and loop.exit_code == 1
    assert not [c for c in rec.of(CommandSent) if c.op == "send"]  # the failed command is not reported sent


@pytest.mark.parametrize(("signum", "code"), [(signal.SIGINT, 130), (signal.SIGTERM, 143)])
def test_signal_homes_the_hand_and_ends_with_its_exit_code(signum, code):
    clock = TestClock()
    t0 = clock()
    loop, rec = _mid_approach(clock)
    drive(loop, t0 + 0.8)
    assert loop.ctl.state is ControllerState.APPROACH
    with _signals(lambda: loop):
        os.kill(os.getpid(), signum)  # the session's handler runs in this (the main) thread
        t_signal = clock()
        os.kill(os.getpid(), signum)  # a second one before the safe state: ignored
        assert not drive(loop, t0 + 5.0)
        loop.finish()
        with pytest.raises(KeyboardInterrupt):  # one during the teardown interrupts it
            os.kill(os.getpid(), signum)
            threading.Event().wait(0.5)  # the handler runs at the next bytecode boundary
    st = _safe(rec, "signal")
    assert st.detail == signal.Signals(signum).name and st.detected_s == pytest.approx(t_signal)
    _assert_safe_after(loop, rec, st)
    assert loop.exit_code == code and rec.of(AttemptEnded)[0].result.status == "aborted"
    assert signal.getsignal(signum) is not None and signal.getsignal(signal.SIGINT) is signal.default_int_handler


def test_a_command_outside_the_limits_is_refused_never_sent():
    clock = TestClock()
    t0 = clock()
    loop, rec = _mid_approach(clock)
    hand_model = loop.pipeline.hand

    def wild(grasp, T):  # noqa: ANN001
        return HandCommand(wps_deg=0.0, wfe_deg=0.0, fingers=0.5, wps_cmd=500, wfe_cmd=50, fingers_cmd=30)

    hand_model.map_grasp = wild
    drive(loop, t0 + 3.0)
    st = _safe(rec, "command_refused")
    assert "wps_cmd" in st.detail
    _assert_safe_after(loop, rec, st)
    driver = loop.guard.driver
    assert not [r for r in driver.records if r.op == "send"]  # nothing reached the driver
    del hand_model.map_grasp
    drive(loop, t0 + 8.0)
    loop.finish()
    assert [a.result.status for a in rec.of(AttemptEnded)] == ["driver_error", "grasped"]


def test_a_failing_recorder_is_a_fault_that_ends_the_session_a_failing_view_is_dropped():
    class Broken:
        def __init__(self, after: int) -> None:
            self.after, self.n = after, 0

        def handle(self, event) -> None:  # noqa: ANN001
            self.n += 1
            if self.n > self.after:
                raise InputError("recording: R/rgb/000041.png: No space left on device")

        def close(self) -> None:
            pass

    clock = TestClock()
    t0 = clock()
    view = Broken(after=5)
    loop, rec = _mid_approach(clock, critical=[Broken(after=60)], observers=[view])
    assert not drive(loop, t0 + 5.0)
    loop.finish()
    st = _safe(rec, "recording_error")
    assert "No space left" in st.detail
    _assert_safe_after(loop, rec, st)
    assert view not in loop.observers and loop.exit_code == 1


def test_a_hand_error_outside_the_controller_is_caught_by_the_guard():
    """The loop's own go_home (a fault in IDLE) on a failing driver: the guard records it, the session ends."""
    clock = TestClock()
    t0 = clock()
    hand = FailingHand(clock)
    loop, rec = make_loop(clock, hand=hand, emg=FakeEmg(clock, cocontraction_at(t0 + 10.0),
                                                        silences=((t0 + 0.5, t0 + 3.0),)))
    hand.fail_home = True
    assert not drive(loop, t0 + 3.0)
    loop.finish()
    assert [s.reason for s in rec.of(SafeState)][:2] == ["emg_lost", "hand_error"]
    assert loop.exit_code == 1 and isinstance(loop.guard.fault, OSError)
    assert not isinstance(loop.guard.fault, ByoggError)


def test_threads_end():
    """The worker threads the tests started are gone (daemon threads, but they must end by themselves)."""
    threading.Event().wait(0.05)
    left = [t.name for t in threading.enumerate() if t.name == "byogg-perception" and t.is_alive()]
    assert len(left) <= 1  # at most the last test's worker, stopping


def test_an_interrupt_during_the_teardown_still_closes_the_devices():
    done = []

    def step(name, fail=None):  # noqa: ANN001
        def fn():
            done.append(name)
            if fail is not None:
                raise fail
        return fn

    steps = [("hand", step("hand", KeyboardInterrupt()), True), ("emg", step("emg", OSError("gone")), True),
             ("camera", step("camera"), True), ("recorder", step("recorder"), False)]
    with pytest.raises(KeyboardInterrupt):
        _teardown(steps)
    assert done == ["hand", "emg", "camera"]  # the recorder's flush skipped, every device closed


def test_a_recorder_failing_on_a_safe_state_still_ends_the_session():
    class FailsOnSafeState:
        def handle(self, event) -> None:  # noqa: ANN001
            if isinstance(event, SafeState):
                raise InputError("recording: R/log.jsonl: No space left on device")

        def close(self) -> None:
            pass

    clock = TestClock()
    t0 = clock()
    loop, rec = _mid_approach(clock, critical=[FailsOnSafeState()],
                              camera=FakeCamera(clock, stalls=((t0 + 0.7, t0 + 2.0),)))
    assert not drive(loop, t0 + 5.0)
    loop.finish()
    assert [s.reason for s in rec.of(SafeState)] == ["camera_stall", "recording_error"]
    assert loop.exit_code == 1 and "No space left" in rec.of(SafeState)[-1].detail
