"""A recorded session replays with ``byogg run`` to the same decisions: trigger frame, status, selected grasp.

The session is built the way the live loop makes it: a ``folder`` camera and a ``csv`` EMG source play a
recording on a session clock that advances irregularly (so the camera drops frames and the recording's
frame numbers are not the camera's), and the attempt is what the pipeline and the controller make of the
frames the loop took and the EMG samples up to each frame's capture time. The recorder writes it; then
``run_to_dir`` on the recording, from its EMG and from the attempt's own config.toml, must agree.
"""

from __future__ import annotations

import json
import shutil
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pytest

from byogg.control import TRIGGER
from byogg.io.sequence import write_emg_csv
from byogg.live.events import (
    AttemptEnded,
    EmgReceived,
    FrameProcessed,
    SafeState,
    SessionEnded,
    SessionStarted,
)
from byogg.live.recorder import SessionRecorder
from byogg.live.session_summary import summarize_session
from byogg.live.sources import CsvEmg, CsvEmgConfig, FolderCamera, FolderCameraConfig
from byogg.pipeline import Pipeline
from byogg.run import load_run_config, replay_sequence, run_config_table, run_to_dir
from byogg.types import ControllerState, RgbFrame

T0 = 1000.0  # the session clock at the start


class Clock:
    def __init__(self, t_s: float) -> None:
        self.t_s = t_s

    def __call__(self) -> float:
        return self.t_s


@dataclass
class _Taken:
    """The frames the loop took and the EMG it read, as a sequence the replay takes (in memory)."""

    frames_taken: list[RgbFrame]
    emg: np.ndarray
    root: Path = field(default=Path("live"))

    def __len__(self) -> int:
        return len(self.frames_taken)

    def frames(self, start: int = 0):
        yield from self.frames_taken[start:]


def _live_session(seq_dir: Path, cfg, seed: int = 2):
    """Play ``seq_dir`` through the sources on an irregular clock; the events of the session and its attempt."""
    clock = Clock(T0)
    cam = FolderCamera(FolderCameraConfig(path=str(seq_dir)))
    emg = CsvEmg(CsvEmgConfig(path=str(seq_dir)))
    cam.open(clock)
    emg.open(clock)  # the same moment: the two play in step
    rng = np.random.default_rng(seed)
    config = {**run_config_table(cfg), "live": {"camera": {"name": "folder"}, "emg": {"name": "csv"}}}
    events: list = [SessionStarted(t_s=T0, components={"camera": "folder", "emg": "csv", "hand": "simulated"},
                                   config=config, intrinsics_K_px=cam.intrinsics.K_px,
                                   size_wh=cam.intrinsics.size_wh, fps=cam.fps)]
    taken, samples = [], []
    while not cam.exhausted:
        clock.t_s += rng.uniform(0.6, 2.2) / 30.0  # the loop is sometimes slower than the camera
        got = emg.read()
        if got:
            samples += got
            events.append(EmgReceived(t_s=clock.t_s, samples=tuple(got)))
        frame = cam.read(0.0)
        if frame is not None:
            taken.append(frame)
            events.append(FrameProcessed(frame=frame, received_s=clock.t_s, processed_s=clock.t_s + 0.004,
                                         state=ControllerState.IDLE, dropped_total=cam.dropped))
    emg_rows = np.array([[s.t_s, s.open, s.close] for s in samples])
    trig = cfg.trigger
    res = replay_sequence(_Taken(taken, emg_rows), Pipeline.from_config(cfg.pipeline), controller=cfg.controller,
                          trigger="emg", emg_detector=TRIGGER.create(trig.name, **dict(trig.params)))
    attempt_frames = tuple(f for f in taken if f.index >= res.trigger_frame)
    events.append(AttemptEnded(t_s=clock.t_s, attempt=1, result=res, frames=attempt_frames))
    events.append(SafeState(t_s=clock.t_s + 0.01, reason="stopped", detected_s=clock.t_s))
    events.append(SessionEnded(t_s=clock.t_s + 0.02, summary={**summarize_session(events), "ended": True}))
    return events, res, cam.dropped


@pytest.fixture(scope="module")
def recorded(analytic_seq, tmp_path_factory):
    tmp = tmp_path_factory.mktemp("replay")
    seq_dir = tmp / "S"
    shutil.copytree(analytic_seq[0], seq_dir)
    t = np.arange(0.0, 1.4, 0.01)
    on = (t > 0.1) & (t < 0.2)  # a co-contraction at 0.1-0.2 s
    write_emg_csv(seq_dir / "emg.csv", np.c_[t, np.where(on, 3.0, 0.2), np.where(on, 3.0, 0.2)])
    cfg = load_run_config(None, ['trigger.source="emg"', "pipeline.seed=5"])
    events, live, dropped = _live_session(seq_dir, cfg)
    R = tmp / "R"
    rec = SessionRecorder(R)
    for e in events:
        rec.handle(e)
    rec.close()
    assert rec.error is None
    return R, cfg, live, dropped, tmp


def test_the_session_is_worth_replaying(recorded):
    R, cfg, live, dropped, _ = recorded
    assert live.status == "grasped" and live.selected is not None
    session = json.loads((R / "session.json").read_text())
    (a,) = session["attempts"]
    assert dropped > 0 and a["camera_trigger_frame"] != a["trigger_frame"]  # the two numberings differ
    assert session["frames"]["dropped"] == dropped


def test_byogg_run_on_the_recording_makes_the_same_decisions(recorded):
    R, cfg, live, _, tmp = recorded
    (a,) = json.loads((R / "session.json").read_text())["attempts"]
    recorded_result = json.loads((R / "attempts" / "001" / "result.json").read_text())
    from_emg = run_to_dir(R, tmp / "from_emg", cfg)  # [trigger] source = "emg": the recorded EMG
    from_attempt = run_to_dir(R, tmp / "from_attempt", load_run_config(R / "attempts" / "001" / "config.toml"))
    for res in (from_emg, from_attempt):
        assert (res.trigger_frame, res.status, res.selected) == (a["trigger_frame"], a["status"], a["selected"])
        assert (res.trigger_frame, res.grasp_frame) == (recorded_result["trigger_frame"], recorded_result["grasp_frame"])
        assert res.selected == live.selected and len(res.reference.grasps) == len(live.reference.grasps)
        np.testing.assert_allclose(res.reference.grasps.poses(), live.reference.grasps.poses(), atol=1e-12)
        assert [p.timestamp_s for p in res.poses] == [p.timestamp_s - T0 for p in live.poses]  # the real times
    replayed = json.loads((tmp / "from_attempt" / "result.json").read_text())
    for key in ("trigger_frame", "grasp_frame", "status", "hand", "n_grasps", "tracking_lost_frames"):
        assert replayed[key] == recorded_result[key], key
    assert replayed["selected"]["index"] == recorded_result["selected"]["index"]


def test_the_real_loop_recorded_replays_to_the_same_decisions(analytic_seq, tmp_path):
    """The live loop itself on a ``folder`` camera and a ``csv`` EMG source, in real time."""
    from byogg.hw.simulated import SimulatedProsthesis
    from byogg.live import loop as loop_mod
    from byogg.live.config import LiveSettings

    seq_dir = tmp_path / "S"
    shutil.copytree(analytic_seq[0], seq_dir)
    t = np.arange(0.0, 1.6, 0.01)
    on = (t > 0.1) & (t < 0.2)
    write_emg_csv(seq_dir / "emg.csv", np.c_[t, np.where(on, 3.0, 0.2), np.where(on, 3.0, 0.2)])
    cfg = load_run_config(None, ['trigger.source="emg"', "pipeline.seed=5", "controller.t_grasp_s=0.2",
                                 "controller.hold_s=0.2", "controller.release_s=0.2"])
    start = time.monotonic()

    def clock() -> float:
        return T0 + (time.monotonic() - start)

    cam = FolderCamera(FolderCameraConfig(path=str(seq_dir)))
    emg = CsvEmg(CsvEmgConfig(path=str(seq_dir)))
    cam.open(clock)
    emg.open(clock)
    R = tmp_path / "R"
    rec = SessionRecorder(R)
    trig = cfg.trigger
    with SimulatedProsthesis(clock=clock) as hand:
        loop = loop_mod.LiveLoop(
            camera=cam, emg=emg, hand=hand, pipeline=Pipeline.from_config(cfg.pipeline), controller=cfg.controller,
            trigger=TRIGGER.create(trig.name, **dict(trig.params)),
            settings=LiveSettings(max_attempts=1, worker_timeout_s=30.0, camera_stall_s=3.0, emg_lost_s=3.0),
            # watchdogs of 3 s: a loaded test machine is no fault
            critical=[rec], clock=clock, components={"camera": "folder", "emg": "csv"},
            config={**run_config_table(cfg), "live": {}},
        )
        assert loop.run() == 0
    rec.close()
    assert rec.error is None
    session = json.loads((R / "session.json").read_text())
    (a,) = session["attempts"]
    assert a["status"] == "grasped" and a["selected"] is not None
    for res in (run_to_dir(R, tmp_path / "from_emg", cfg),
                run_to_dir(R, tmp_path / "from_attempt", load_run_config(R / "attempts" / "001" / "config.toml"))):
        assert (res.trigger_frame, res.status, res.selected) == (a["trigger_frame"], a["status"], a["selected"])
        assert res.grasp_frame == a["grasp_frame"]
