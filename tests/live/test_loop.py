"""The live loop on fakes (virtual time): one attempt from the EMG trigger to home, the events and their order,
frames kept while the worker computes the reference, the command rate, the stop conditions."""

from __future__ import annotations

import io
import threading

import numpy as np
import pytest
from fakes import (
    FakeCamera,
    FakeEmg,
    Recorder,
    TestClock,
    cocontraction_at,
    drive,
    fake_pipeline,
    make_frame,
    make_loop,
)

from byogg.control import CoContractionDetector, ControllerConfig
from byogg.hw.simulated import SimulatedProsthesis
from byogg.live.config import LiveConfig, LiveSettings
from byogg.live.events import (
    AttemptEnded,
    CommandSent,
    EmgReceived,
    FrameProcessed,
    SafeState,
    SessionEnded,
    SessionStarted,
    Transition,
)
from byogg.live.safety import CommandLimits
from byogg.live.session import SessionParts, run_session
from byogg.live.status import StatusLine
from byogg.types import ControllerState, HandCommand


def _one_attempt(settings: LiveSettings | None = None, **kw):
    clock = TestClock()
    t_trigger = clock() + 0.5
    loop, rec = make_loop(clock, emg=FakeEmg(clock, cocontraction_at(t_trigger)),
                          settings=settings or LiveSettings(max_attempts=1), **kw)
    ended = not drive(loop, clock() + 20.0)
    loop.finish()
    return loop, rec, t_trigger, ended


def test_one_attempt_from_trigger_to_home():
    loop, rec, t_trigger, ended = _one_attempt()
    assert ended, "max_attempts = 1 ends the session once IDLE"
    assert isinstance(rec.events[0], SessionStarted) and isinstance(rec.events[-1], SessionEnded)
    [att] = rec.of(AttemptEnded)
    r = att.result
    assert r.status == "grasped" and r.selected == 0 and r.command is not None
    # F0 is the first frame captured at or after the trigger sample (frame i at t0 + i/30)
    f0 = r.trigger_frame
    t0 = loop.t0_s
    assert t0 + f0 / 30 >= t_trigger - 1e-9 > t0 + (f0 - 1) / 30
    # the attempt's frames: F0 then every frame until the distance trigger, in order, none skipped
    idx = [p.index for p in r.poses]
    assert idx == list(range(f0, r.grasp_frame + 1))
    assert [f.index for f in att.frames] == idx
    ops = [c.op for c in rec.of(CommandSent)]
    assert ops == ["send", "close_fingers", "go_home", "go_home"]  # the grasp, its release, the session's end
    send = rec.of(CommandSent)[0]
    assert send.capture_s == pytest.approx(t0 + r.grasp_frame / 30) and send.command == r.command
    [end_state] = rec.of(SafeState)
    assert end_state.reason == "stopped" and "max_attempts" in end_state.detail
    assert loop.exit_code == 0


def test_event_order_and_every_frame_reported_once():
    loop, rec, _, _ = _one_attempt()
    frames = [e.frame.index for e in rec.of(FrameProcessed)]
    assert frames == sorted(frames) and len(frames) == len(set(frames))
    assert loop.camera.dropped == 0 and frames == list(range(len(frames)))
    kinds = [type(e).__name__ for e in rec.events if not isinstance(e, (FrameProcessed, EmgReceived))]
    i_ref, i_send = kinds.index("ReferenceReady"), kinds.index("CommandSent")
    assert kinds[0] == "SessionStarted" and i_ref < i_send < kinds.index("AttemptEnded")
    # a transition precedes the command it led to
    tr = rec.of(Transition)
    assert [(t.from_state, t.to_state) for t in tr[:2]] == [(ControllerState.IDLE, ControllerState.APPROACH),
                                                            (ControllerState.APPROACH, ControllerState.GRASPING)]
    ev = rec.events
    assert ev.index(tr[1]) < ev.index(rec.of(CommandSent)[0])
    # pose reported with the frame: F0 at the identity, later frames moving forward
    fp = {e.frame.index: e for e in rec.of(FrameProcessed)}
    r = rec.of(AttemptEnded)[0].result
    np.testing.assert_allclose(fp[r.trigger_frame].T_world_cam, np.eye(4))
    assert fp[r.grasp_frame].candidate == 0 and fp[r.grasp_frame].state is ControllerState.GRASPING
    assert fp[r.trigger_frame + 1].T_world_cam[2, 3] == pytest.approx(0.02)


@pytest.mark.parametrize("max_lag_frames", [100, 3])
def test_frames_kept_while_the_reference_is_computed_then_caught_up(max_lag_frames):
    """The reference job holds the worker: the approach frames wait in order and are tracked after it; when
    more than ``max_lag_frames`` wait, every second one is left out (never two in a row, never the newest)."""
    clock = TestClock()
    loop, rec = make_loop(clock, emg=FakeEmg(clock, cocontraction_at(clock() + 0.5)),
                          settings=LiveSettings(max_attempts=1, max_lag_frames=max_lag_frames))
    depth = loop.pipeline.depth
    depth.hang = threading.Event()
    drive(loop, clock() + 0.9, settle_s=0.01)  # the reference is stuck for ~0.4 s of session time
    att = loop.attempt
    assert att is not None and len(att.fifo) > 10  # F0 and the frames since, kept
    kept = [f.index for f, _ in att.fifo]
    depth.hang.set()
    drive(loop, clock() + 10.0)
    loop.finish()
    r = rec.of(AttemptEnded)[0].result
    assert r.status == "grasped"
    tracked = [p.index for p in r.poses if p.index <= kept[-1]]
    reported = [e.frame.index for e in rec.of(FrameProcessed) if kept[0] <= e.frame.index <= kept[-1]]
    assert tracked == reported  # what was tracked is what was reported (and recorded)
    assert tracked[0] == kept[0] and tracked[-1] == kept[-1] and set(tracked) <= set(kept)
    assert loop.pipeline.odometry.updates[: len(tracked) - 1] == tracked[1:]
    left_out = [i for i in kept if i not in tracked]
    if max_lag_frames >= len(kept):
        assert not left_out
    else:
        assert len(left_out) >= (len(kept) - max_lag_frames) // 2 - 1
        assert all(b - a > 1 for a, b in zip(left_out, left_out[1:], strict=False))  # never two in a row
        assert rec.of(SessionEnded)[0].summary["frames_skipped"] == len(left_out)


def test_command_rate_spaces_commands_and_home_never_waits():
    clock = TestClock()
    loop, rec = make_loop(clock, settings=LiveSettings(command_hz=2.0))
    g = loop.guard
    g.go_home()
    t_home = clock()
    cmd = HandCommand(wps_deg=0.0, wfe_deg=0.0, fingers=0.0, wps_cmd=10, wfe_cmd=60, fingers_cmd=0)
    g.send(cmd)  # due 0.5 s after the home command: waits
    assert g.waiting and rec.of(CommandSent)[-1].op == "go_home"
    drive(loop, t_home + 0.45)
    assert g.waiting
    drive(loop, t_home + 0.6)
    assert not g.waiting and rec.of(CommandSent)[-1].op == "send"
    assert rec.of(CommandSent)[-1].t_s - t_home >= 0.5 - 1e-9
    g.send(cmd)
    g.go_home()  # home at once, the waiting command dropped
    assert not g.waiting and rec.of(CommandSent)[-1].op == "go_home"
    loop.finish()


def test_duration_stops_once_idle_and_triggers_after_it_are_ignored():
    clock = TestClock()
    t0 = clock()
    loop, rec = make_loop(clock, emg=FakeEmg(clock, cocontraction_at(t0 + 0.5, t0 + 3.0)),
                          settings=LiveSettings(duration_s=1.0))
    assert not drive(loop, t0 + 30.0)
    loop.finish()
    assert len(rec.of(AttemptEnded)) == 1  # the attempt begun before 1 s finished; the 3 s trigger ignored
    assert rec.of(SafeState)[-1].reason == "stopped" and "duration" in rec.of(SafeState)[-1].detail


def test_a_recorded_camera_that_ends_ends_the_session():
    clock = TestClock()
    loop, rec = make_loop(clock, camera=FakeCamera(clock, n_frames=20, ends=True))
    assert not drive(loop, clock() + 5.0)
    loop.finish()
    assert rec.of(SafeState)[-1].reason == "stopped" and "ended" in rec.of(SafeState)[-1].detail
    assert not [s for s in rec.of(SafeState) if s.reason == "camera_stall"]


def test_dropped_frames_counted_and_the_newest_taken():
    clock = TestClock()
    loop, rec = make_loop(clock)
    drive(loop, clock() + 0.2)
    clock.advance(0.25)  # the loop was away: the camera captured ~7 frames meanwhile
    drive(loop, clock() + 0.1)
    loop.finish()
    fp = rec.of(FrameProcessed)
    gaps = [b.frame.index - a.frame.index for a, b in zip(fp, fp[1:], strict=False)]
    assert max(gaps) >= 7 and fp[-1].dropped_total == loop.camera.dropped >= 6


def test_status_line_says_what_the_session_does():
    out = io.StringIO()
    clock = TestClock()
    loop, rec = make_loop(clock, emg=FakeEmg(clock, cocontraction_at(clock() + 0.5)),
                          settings=LiveSettings(max_attempts=1), observers=[StatusLine(out, every_s=0.05)])
    drive(loop, clock() + 20.0)
    loop.finish()
    text = out.getvalue()
    assert "live: started (camera=fake)" in text and "live: attempt 1 grasped" in text
    assert "live: SAFE STATE (stopped)" in text and "live: ended (stopped" in text
    line = next(ln for ln in text.splitlines() if ln.startswith("live ") and "APPROACH" in ln)
    assert "fps" in line and "camera ok" in line and "\r" not in text  # not a terminal: plain lines
    tty = StatusLine(io.StringIO(), tty=True)
    assert tty.every_s == 0.5 and StatusLine(io.StringIO(), tty=False).every_s == 5.0


def test_a_component_that_follows_the_session_gets_the_events():
    """run_session adds the observer of a source that has one (the sim rig's user follows the session so)."""
    clock = TestClock()
    follower = Recorder()

    class FollowingCamera(FakeCamera):
        @property
        def observer(self):
            return follower if self.opened else None

    camera = FollowingCamera(clock, raise_at_s=clock() + 0.3)
    emg = FakeEmg(clock)
    cfg = LiveConfig(live=LiveSettings(status=False))
    pipe = fake_pipeline()
    parts = SessionParts(cfg, {}, pipe, CommandLimits.of_hand_model(pipe.hand), CoContractionDetector(), camera,
                         emg, SimulatedProsthesis(clock=clock))
    out = run_session(cfg, clock=clock, parts=parts)
    assert out.exit_code == 1 and out.summary["end"]["reason"] == "camera_error"
    assert isinstance(follower.events[0], SessionStarted) and isinstance(follower.events[-1], SessionEnded)
    assert camera.closed and emg.closed and not parts.hand.is_connected


@pytest.mark.parametrize("emg_after_trigger", [True, False])
def test_an_approach_given_up_while_frames_wait_reports_them_in_order(emg_after_trigger):
    """The controller gives up (approach_timeout_s) while approach frames wait for a stuck reference: every frame
    is still reported once and in the order taken (the waiting ones before the newer ones): a recording of it
    is a sequence with increasing times, which replays. With EMG samples the controller sees the time-out when
    they come (before a frame goes to the worker); without, at the tick's timers (before the next frame)."""
    clock = TestClock()
    ctl = ControllerConfig(t_grasp_s=0.3, hold_s=0.3, release_s=0.5, approach_timeout_s=0.3)
    silences = () if emg_after_trigger else ((clock() + 0.75, clock() + 100.0),)
    loop, rec = make_loop(clock, emg=FakeEmg(clock, cocontraction_at(clock() + 0.5), silences=silences),
                          controller=ctl, settings=LiveSettings(max_attempts=1, emg_lost_s=0.0))
    depth = loop.pipeline.depth
    depth.hang = threading.Event()
    drive(loop, clock() + 1.2, settle_s=0.01)  # the trigger at 0.5 s; the approach is given up at about 0.8 s
    assert loop.ctl.state is ControllerState.RELEASE and loop.attempt is not None
    depth.hang.set()
    drive(loop, clock() + 3.0)
    loop.finish()
    frames = [e.frame for e in rec.of(FrameProcessed)]
    assert [f.index for f in frames] == sorted(f.index for f in frames) and len({f.index for f in frames}) == len(frames)
    times = [f.timestamp_s for f in frames]
    assert all(b > a for a, b in zip(times, times[1:], strict=False))
    assert rec.of(AttemptEnded)[0].result.status != "grasped"


def test_a_frame_not_captured_after_the_previous_one_is_left_out():
    """Frame 5 comes with frame 4's capture time, frame 6 with frame 3's: both left out (counted as dropped, in
    the summary), the others taken: the frames reported (and recorded) have strictly increasing times."""
    clock = TestClock()
    earlier = {5: 1, 6: 3}  # frame -> how many frame periods before its own time it says it was captured

    def frame_fn(i: int, t_s: float):
        return make_frame(i, t_s - earlier.get(i, 0) / 30.0)

    loop, rec = make_loop(clock, camera=FakeCamera(clock, frame_fn=frame_fn),
                          emg=FakeEmg(clock, cocontraction_at(clock() + 10.0)))
    drive(loop, clock() + 0.5)
    loop.finish()
    fp = rec.of(FrameProcessed)
    indices = [e.frame.index for e in fp]
    assert 5 not in indices and 6 not in indices and {4, 7} <= set(indices)
    times = [e.frame.timestamp_s for e in fp]
    assert all(b > a for a, b in zip(times, times[1:], strict=False))
    summary = rec.of(SessionEnded)[0].summary
    assert summary["frames_out_of_order"] == 2 and summary["frames"]["dropped"] == 2 + loop.camera.dropped
