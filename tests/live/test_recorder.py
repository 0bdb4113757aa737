"""The session recorder: the input contract, the attempts' run outputs, the log and session.json; a slow
writer never blocks handle(); a full disk or an unwritable folder stops the recording, leaving whole files."""

from __future__ import annotations

import collections
import errno
import json
import threading
import time
from pathlib import Path

import cv2
import numpy as np
import pytest
import tomllib

import byogg.live.recorder as recorder_mod
from byogg.errors import InputError
from byogg.geometry.camera import Intrinsics
from byogg.hw.sources import EmgSample
from byogg.io.images import read_depth_png, read_rgb
from byogg.io.sequence import open_sequence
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
from byogg.live.recorder import SessionRecorder
from byogg.live.session_summary import summarize_session
from byogg.run.config import load_run_config
from byogg.run.result import FramePose, RunResult
from byogg.types import ControllerState, HandCommand, RgbFrame

K = Intrinsics(fx=30.123456789012, fy=31.0, cx=15.5, cy=11.5, width_px=32, height_px=24)
T0 = 100.0  # the session clock at the start
CAMERA_INDICES = [0, 2, 3, 5, 6, 9]  # the camera dropped 1, 4, 7 and 8
CONFIG = {
    "pipeline": {"seed": 3},
    "trigger": {"source": "emg", "name": "cocontraction", "params": {"threshold_norm": 2.0}},
    "live": {"camera": {"name": "folder", "params": {"path": "S"}}},
}


def _frame(i: int, depth: bool = True) -> RgbFrame:
    rng = np.random.default_rng(i)
    d = (rng.integers(300, 2000, (24, 32)) / 1000.0).astype(np.float32) if depth else None
    return RgbFrame(image_rgb_u8=rng.integers(0, 255, (24, 32, 3), dtype=np.uint8), intrinsics=K,
                    timestamp_s=T0 + 0.05 + i / 30.0, index=i, depth_sensor_m=d)


def _processed(i: int, dropped: int = 0, depth: bool = True) -> FrameProcessed:
    f = _frame(i, depth)
    return FrameProcessed(frame=f, received_s=f.timestamp_s + 0.004, processed_s=f.timestamp_s + 0.014,
                          state=ControllerState.IDLE, dropped_total=dropped)


def _started() -> SessionStarted:
    return SessionStarted(t_s=T0, components={"camera": "folder", "emg": "csv", "hand": "simulated"},
                          config=CONFIG, intrinsics_K_px=K.K_px, size_wh=(32, 24), fps=30.0)


def _attempt(trigger: int, frames: list[int]) -> AttemptEnded:
    fr = [_frame(i) for i in frames]
    poses = [FramePose(f.index, f.timestamp_s, np.eye(4), True, None, float("inf")) for f in fr]
    res = RunResult(status="no_grasps", trigger_frame=trigger, grasp_frame=None, reference=None, poses=poses,
                    selected=None, command=None, timings_ms={}, components={"depth": "sensor"},
                    first_frame=fr[0], transitions=[{"t_s": fr[0].timestamp_s, "event": "trigger"}])
    return AttemptEnded(t_s=fr[-1].timestamp_s + 0.02, attempt=1, result=res, frames=tuple(fr))


def _session() -> list:
    """A short session: 6 frames (with depth), EMG, a trigger, an attempt on frames 3..6, commands, the end."""
    ev = [_started()]
    samples = [EmgSample(T0 + 0.01 * k, 0.1 * k, 0.2) for k in range(10)]
    ev.append(EmgReceived(t_s=T0 + 0.05, samples=tuple(samples[:5])))
    for n, i in enumerate(CAMERA_INDICES):
        ev.append(_processed(i, dropped=i - n))
        if i == 3:
            ev.append(Transition(t_s=T0 + 0.16, event="trigger", from_state=ControllerState.IDLE,
                                 to_state=ControllerState.APPROACH, actions=("RequestGrasps",)))
            ev.append(EmgReceived(t_s=T0 + 0.16, samples=tuple(samples[5:])))
    cmd = HandCommand(wps_deg=10.0, wfe_deg=0.0, fingers=0.5, wps_cmd=10, wfe_cmd=50, fingers_cmd=30)
    ev.append(CommandSent(t_s=T0 + 0.30, op="send", command=cmd, capture_s=T0 + 0.25))
    ev.append(_attempt(3, [3, 5, 6]))
    ev.append(SafeState(t_s=T0 + 0.40, reason="stopped", detail="end", detected_s=T0 + 0.39))
    ev.append(_ended(ev, T0 + 0.41, trials=0))
    return ev


def _ended(events: list, t_s: float, **loop_figures) -> SessionEnded:
    """The end of a session as the loop emits it: its summary of the events, with its own figures."""
    return SessionEnded(t_s=t_s, summary={**summarize_session(events), "ended": True, **loop_figures})


def _record(tmp_path, events, **kw) -> SessionRecorder:
    rec = SessionRecorder(tmp_path / "R", **kw)
    for e in events:
        rec.handle(e)
    rec.close()
    return rec


def test_a_session_is_recorded_in_the_input_contract(tmp_path):
    rec = _record(tmp_path, _session())
    assert rec.error is None
    R = tmp_path / "R"
    seq = open_sequence(R)
    assert len(seq) == len(CAMERA_INDICES) and seq.has_depth and seq.fps == 30.0
    assert seq.intrinsics == K  # every digit of fx
    for k, i in enumerate(CAMERA_INDICES):  # frame k of the recording is camera frame i, bit for bit
        f = _frame(i)
        assert seq.timestamp_s(k) == f.timestamp_s - T0  # the real capture times, since the session's start
        np.testing.assert_array_equal(read_rgb(seq.rgb_paths[k]), f.image_rgb_u8)
        np.testing.assert_array_equal(read_depth_png(seq.depth_paths[k]), f.depth_sensor_m)
    emg = seq.emg
    assert emg.shape == (10, 3)
    np.testing.assert_array_equal(emg[:, 0], [T0 + 0.01 * k - T0 for k in range(10)])
    np.testing.assert_array_equal(emg[:, 1], [0.1 * k for k in range(10)])
    meta = json.loads((R / "meta.json").read_text())
    assert meta["t0_s"] == T0 and meta["n_frames"] == 6 and meta["source"] == "byogg live"
    assert tomllib.loads((R / "config.toml").read_text()) == CONFIG
    assert not (R / "poses.txt").exists()

    log = [json.loads(line) for line in (R / "log.jsonl").read_text().splitlines()]
    kinds = [r["kind"] for r in log]
    assert kinds[0] == "session_started" and kinds.count("frame") == 6 and kinds[-1] == "session_ended"
    assert {"transition", "command", "attempt", "safe_state"} <= set(kinds)
    frames = [r for r in log if r["kind"] == "frame"]
    assert [r["index"] for r in frames] == CAMERA_INDICES and [r["recorded"] for r in frames] == list(range(6))
    assert frames[0]["loop_ms"] == pytest.approx(10.0) and frames[0]["capture_s"] == pytest.approx(0.05)
    cmd = next(r for r in log if r["kind"] == "command")
    assert cmd["latency_ms"] == pytest.approx(50.0) and cmd["command"]["wps_cmd"] == 10


def test_an_attempt_is_written_in_the_run_contract_in_the_recordings_numbers(tmp_path):
    _record(tmp_path, _session())
    R = tmp_path / "R"
    out = R / "attempts" / "001"
    result = json.loads((out / "result.json").read_text())
    # camera frames 3, 5, 6 are frames 2, 3, 4 of the recording
    assert result["trigger_frame"] == 2 and result["status"] == "no_grasps"
    assert result["transitions"][0]["t_s"] == pytest.approx(0.05 + 3 / 30.0)
    traj = np.loadtxt(out / "trajectory.txt")
    np.testing.assert_array_equal(traj[:, 0].round(6), [round(0.05 + i / 30.0, 6) for i in (3, 5, 6)])
    cfg = load_run_config(out / "config.toml")  # replays the attempt: from its trigger frame, the session's seed
    assert cfg.trigger.source == "frame" and cfg.trigger.frame == 2 and cfg.pipeline.seed == 3
    assert cfg.trigger.params["threshold_norm"] == 2.0
    session = json.loads((R / "session.json").read_text())
    (a,) = session["attempts"]
    assert a == {"attempt": 1, "t_s": pytest.approx(0.05 + 6 / 30 + 0.02), "status": "no_grasps",
                 "trigger_frame": 2, "grasp_frame": None, "selected": None, "n_grasps": 0,
                 "camera_trigger_frame": 3, "camera_grasp_frame": None, "outputs": "attempts/001"}
    assert session["frames"] == {"received": 10, "processed": 6, "dropped": 4}
    assert session["recording"]["complete"] and session["recording"]["frames_recorded"] == 6
    assert session["trials"] == 0  # the loop's own summary, added
    assert session["safe_states"][0]["reason"] == "stopped"


def test_session_json_is_the_summary_the_session_ended_with(tmp_path):
    """One summary: session.json holds what SessionEnded carries (the loop's), not a count of its own, with the
    attempts renumbered to the recording's frames; without the end it says the session did not end."""
    ev = _session()
    mine = {**ev[-1].summary, "loop_ms": {"p50": 123.0, "p99": 456.0}, "frames": {"received": 99}}
    _record(tmp_path, [*ev[:-1], SessionEnded(t_s=ev[-1].t_s, summary=mine)])
    session = json.loads((tmp_path / "R" / "session.json").read_text())
    assert session["loop_ms"] == {"p50": 123.0, "p99": 456.0} and session["frames"] == {"received": 99}
    assert session["attempts"][0]["trigger_frame"] == 2 and session["attempts"][0]["camera_trigger_frame"] == 3
    _record(tmp_path / "cut", ev[:-1])  # no SessionEnded (the recording stopped first)
    cut = json.loads((tmp_path / "cut" / "R" / "session.json").read_text())
    assert cut["ended"] is False and "loop_ms" not in cut and cut["recording"]["frames_recorded"] == 6


def test_an_attempt_whose_frames_the_recording_cannot_name_keeps_the_cameras_numbers(tmp_path):
    ev = [_started(), _processed(3), _processed(5), _processed(6), _processed(3), _attempt(3, [3, 5, 6])]
    _record(tmp_path, [*ev, _ended(ev, T0 + 1.0)])  # camera frame 3 came twice: the counter went back
    R = tmp_path / "R"
    assert json.loads((R / "attempts" / "001" / "result.json").read_text())["trigger_frame"] == 3
    assert not (R / "attempts" / "001" / "config.toml").exists()
    session = json.loads((R / "session.json").read_text())
    assert session["recording"]["frame_numbering"] == "camera" and session["attempts"][0]["trigger_frame"] == 3
    ev = [_started(), _processed(3), _processed(6), _attempt(3, [3, 5, 6])]  # frame 5 is not in the recording
    _record(tmp_path / "b", ev)
    log = [json.loads(line) for line in (tmp_path / "b" / "R" / "log.jsonl").read_text().splitlines()]
    (a,) = [r for r in log if r["kind"] == "attempt"]
    assert a["frame_numbering"] == "camera" and a["trigger_frame"] is None and a["camera_trigger_frame"] == 3


def test_frames_without_depth_and_a_depth_frame_missing(tmp_path):
    ev = [_started(), _processed(0, depth=False), _processed(1, depth=False)]
    _record(tmp_path, ev)
    assert not (tmp_path / "R" / "depth").exists() and len(open_sequence(tmp_path / "R")) == 2
    ev = [_started(), _processed(0), _processed(1, depth=False)]  # depth/ keeps one PNG per frame
    _record(tmp_path / "b", ev)
    seq = open_sequence(tmp_path / "b" / "R")
    assert seq.has_depth and not seq.frame(1).depth_sensor_m.any()


def test_emg_times_that_do_not_increase_are_counted_and_the_file_stays_readable(tmp_path):
    s = [EmgSample(T0 + 0.5, 1.0, 1.0), EmgSample(T0 + 0.5, 2.0, 2.0), EmgSample(T0 + 0.4, 3.0, 3.0),
         EmgSample(T0 + 0.6, 4.0, 4.0)]
    _record(tmp_path, [_started(), EmgReceived(t_s=T0 + 0.6, samples=tuple(s))])
    emg = np.loadtxt(tmp_path / "R" / "emg.csv", delimiter=",", skiprows=1)
    # the same time: 1 ulp later; an older one: not written (the loop drops it too)
    np.testing.assert_array_equal(emg[:, 0], [0.5, np.nextafter(0.5, 1), T0 + 0.6 - T0])
    np.testing.assert_array_equal(emg[:, 1], [1.0, 2.0, 4.0])
    recording = json.loads((tmp_path / "R" / "session.json").read_text())["recording"]
    assert recording["emg_times_adjusted"] == 1 and recording["emg_samples_out_of_order"] == 1


def test_the_folder_must_be_new_and_writable(tmp_path):
    (tmp_path / "file").write_text("x")
    with pytest.raises(InputError, match="--record .*file is a file"):
        SessionRecorder(tmp_path / "file" / "R")
    (tmp_path / "R").mkdir()
    (tmp_path / "R" / "old.txt").write_text("x")
    with pytest.raises(InputError, match="expected an absent or empty folder"):
        SessionRecorder(tmp_path / "R")


def test_the_first_event_must_start_the_session(tmp_path):
    rec = SessionRecorder(tmp_path / "R")
    with pytest.raises(InputError, match="expected SessionStarted first, got FrameProcessed"):
        rec.handle(_processed(0))
    rec.close()
    with pytest.raises(InputError, match="closed"):
        rec.handle(_started())


def test_a_slow_writer_never_blocks_handle_and_frames_it_cannot_take_are_counted(tmp_path, monkeypatch):
    gate = threading.Event()
    real = recorder_mod._write_some

    def stuck(f, data):  # the disk does not answer until the gate opens
        assert gate.wait(10.0)
        return real(f, data)

    monkeypatch.setattr(recorder_mod, "_write_some", stuck)
    rec = SessionRecorder(tmp_path / "R", max_pending_frames=3)
    times = []
    events = [_started()] + [_processed(i) for i in range(40)]
    for e in events:
        t = time.perf_counter()
        rec.handle(e)
        times.append(time.perf_counter() - t)
    assert max(times) < 0.05, max(times)  # the writer is stuck; handle() still returns at once
    assert rec.frames_recorded == 3 and rec.frames_not_recorded == 37
    gate.set()
    rec.close()
    R = tmp_path / "R"
    assert len(open_sequence(R)) == 3
    log = [json.loads(line) for line in (R / "log.jsonl").read_text().splitlines()]
    frames = [r for r in log if r["kind"] == "frame"]
    assert len(frames) == 40 and sum(r["recorded"] is None for r in frames) == 37  # the timings of every frame
    rec_summary = json.loads((R / "session.json").read_text())["recording"]
    assert rec_summary["frames_not_recorded"] == 37 and not rec_summary["complete"]


def test_a_stalled_writer_stops_the_recording_when_records_pile_up(tmp_path, monkeypatch):
    gate = threading.Event()
    real = recorder_mod._write_some
    monkeypatch.setattr(recorder_mod, "_write_some", lambda f, d: (gate.wait(10.0), real(f, d))[1])
    rec = SessionRecorder(tmp_path / "R", max_pending_records=5)
    rec.handle(_started())
    with pytest.raises(InputError, match="recording: the writer fell 5 records behind"):
        for k in range(10):
            rec.handle(EmgReceived(t_s=T0 + k, samples=(EmgSample(T0 + k, 0.0, 0.0),)))
    assert rec.error.startswith("recording: the writer fell")
    with pytest.raises(InputError, match="fell 5 records behind"):
        rec.handle(_processed(0))
    gate.set()
    rec.close()


def _all_files_whole(R):
    """No temporary file left; every image decodes; every JSON and every line of the appended files parses."""
    assert not [p for p in R.rglob("*") if "partial" in p.name]
    for p in R.rglob("*.png"):
        assert cv2.imread(str(p), cv2.IMREAD_UNCHANGED) is not None, p
    for p in R.rglob("*.json"):
        json.loads(p.read_text())
    if (R / "log.jsonl").exists():
        for line in (R / "log.jsonl").read_text().splitlines(keepends=True):
            assert line.endswith("\n")
            json.loads(line)
    if (R / "emg.csv").exists():
        text = (R / "emg.csv").read_text()
        assert text.startswith("t_s,open,close\n") and text.endswith("\n")
        for line in text.splitlines()[1:]:
            assert len([float(x) for x in line.split(",")]) == 3


def _logical(R, name):
    """The file a write goes to: ``R/rgb/.000003.partial.png`` (an atomic write's temporary) -> ``rgb/000003.png``."""
    p = Path(name).relative_to(R)
    base = p.name[1:].replace(".partial", "") if p.name.startswith(".") and ".partial" in p.name else p.name
    return str(p.parent / base) if str(p.parent) != "." else base


# the file whose write first meets a full disk, and at which of its writes (mid-session for each)
FULL_AT = {"rgb/000003.png": 1, "depth/000002.png": 1, "log.jsonl": 6, "emg.csv": 3, "meta.json": 4}


@pytest.mark.parametrize("target", sorted(FULL_AT))
def test_a_full_disk_stops_the_recording_and_leaves_every_file_whole(tmp_path, monkeypatch, target):
    """From the chosen write on, the disk is full: each write puts half its bytes, then fails."""
    R = tmp_path / "R"
    full = threading.Event()
    real = recorder_mod._write_some
    writes = collections.Counter()

    def disk(f, data):
        name = _logical(R, f.name)
        writes[name] += 1
        if name == target and writes[name] >= FULL_AT[target]:
            full.set()
        if full.is_set():
            real(f, data[: len(data) // 2])
            raise OSError(errno.ENOSPC, "No space left on device", str(f.name))
        return real(f, data)

    monkeypatch.setattr(recorder_mod, "_write_some", disk)
    rec = SessionRecorder(R, checkpoint_s=0.0)
    raised = None
    for e in _session():
        try:
            rec.handle(e)
        except InputError as exc:  # the loop sees it at the next handle
            raised = exc
            break
        time.sleep(0.005)  # let the writer keep up, so the failure comes where it is aimed
    deadline = time.monotonic() + 5.0
    while rec.error is None and time.monotonic() < deadline:
        time.sleep(0.01)
    assert rec.error is not None and rec.error.startswith("recording: ") and "No space left on device" in rec.error
    assert _logical(R, rec.error.split(": ")[1]) == target  # the message names the file
    with pytest.raises(InputError, match="No space left on device"):
        rec.handle(_processed(20))
    rec.close()
    assert raised is None or "No space left" in str(raised)
    _all_files_whole(R)
    meta = json.loads((R / "meta.json").read_text())  # the last checkpoint before the disk filled up
    rgb = sorted((R / "rgb").glob("*.png"))
    assert 0 < meta["n_frames"] <= len(rgb)
    if meta["n_frames"] == len(rgb):  # what was written up to the failure is a sequence
        assert len(open_sequence(R)) == len(rgb)


def test_an_internal_error_in_the_writer_stops_the_recording_loudly(tmp_path, monkeypatch):
    def bug(f, data):
        raise ZeroDivisionError("a bug")

    monkeypatch.setattr(recorder_mod, "_write_some", bug)
    hook_calls = []
    monkeypatch.setattr(threading, "excepthook", lambda args: hook_calls.append(args.exc_type))
    rec = SessionRecorder(tmp_path / "R")
    rec.handle(_started())
    rec.close()
    assert rec.error == "recording: internal error (ZeroDivisionError: a bug)" and hook_calls == [ZeroDivisionError]
    _all_files_whole(tmp_path / "R")
