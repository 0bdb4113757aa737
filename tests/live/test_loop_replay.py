"""The live loop and ``byogg run`` make the same decisions from the same frames: a synthetic sequence played as
a live camera (virtual time) with the real pipeline (sensor depth, antipodal grasps, anchored odometry, the
Hannes hand), against the replay of the same frames."""

from __future__ import annotations

import dataclasses
import shutil
import threading

import numpy as np
import pytest
from fakes import FAST_CONTROLLER, FakeCamera, FakeEmg, TestClock, cocontraction_at, drive, make_loop

from byogg.control import CoContractionDetector
from byogg.io.sequence import open_sequence, write_emg_csv
from byogg.live.config import LiveSettings
from byogg.live.events import AttemptEnded, FrameProcessed, SessionEnded
from byogg.pipeline import Pipeline, PipelineConfig
from byogg.run.replay import replay_sequence


class SlowDepth:
    """The sensor depth, held until ``release`` is set (the frames meanwhile wait for the worker)."""

    def __init__(self, depth) -> None:  # noqa: ANN001
        self.depth, self.release = depth, threading.Event()

    def predict(self, frame):  # noqa: ANN001
        self.release.wait(10.0)
        return self.depth.predict(frame)


def _live(root, t_trigger_rel: float, *, hold_reference: bool, emg_lag_s: float = 0.0):
    seq = open_sequence(root)
    clock = TestClock()
    t0 = clock()

    def frame_fn(i: int, t: float):
        return dataclasses.replace(seq.frame(i), timestamp_s=t)

    camera = FakeCamera(clock, n_frames=len(seq), ends=True, frame_fn=frame_fn, intrinsics=seq.intrinsics)
    emg = FakeEmg(clock, cocontraction_at(t0 + t_trigger_rel), lag_s=emg_lag_s)
    pipe = Pipeline.from_config(PipelineConfig())
    slow = None
    if hold_reference:
        slow = pipe.depth = SlowDepth(pipe.depth)
    loop, rec = make_loop(clock, camera=camera, emg=emg, pipeline=pipe, settings=LiveSettings(max_attempts=1))
    kept = 0
    if slow is not None:
        drive(loop, t0 + t_trigger_rel + 0.3, settle_s=0.01)  # ~9 frames come while D0 is held
        kept = len(loop.attempt.fifo)
        slow.release.set()
    drive(loop, t0 + 30.0, settle_s=5.0)
    loop.finish()
    [att] = rec.of(AttemptEnded)
    return att, rec, kept, seq


class Frames:
    """The frames a live attempt processed, as a sequence a replay reads (their camera numbers kept)."""

    def __init__(self, frames) -> None:  # noqa: ANN001
        self._frames, self.emg, self.root = list(frames), None, "live"

    def __len__(self) -> int:
        return self._frames[-1].index + 1

    def frames(self):
        yield from self._frames


def _replay(frames, trigger_frame: int):
    return replay_sequence(Frames(frames), Pipeline.from_config(PipelineConfig()), controller=FAST_CONTROLLER,
                           trigger="frame", trigger_frame=trigger_frame)


def _same(live, off):
    assert live.status == off.status == "grasped"
    assert live.trigger_frame == off.trigger_frame and live.grasp_frame == off.grasp_frame
    assert live.selected == off.selected and live.command.as_dict() == off.command.as_dict()
    assert [p.index for p in live.poses] == [p.index for p in off.poses]
    for a, b in zip(live.poses, off.poses, strict=True):
        np.testing.assert_array_equal(a.T_world_cam, b.T_world_cam)
        assert (a.candidate, a.tracking_ok) == (b.candidate, b.tracking_ok)
    np.testing.assert_array_equal(live.reference.grasps.contacts_m, off.reference.grasps.contacts_m)


@pytest.mark.parametrize("hold_reference", [False, True], ids=["reference_at_once", "frames_kept_meanwhile"])
def test_live_decides_as_the_replay_of_its_frames(analytic_seq, hold_reference):
    root, _, _ = analytic_seq
    att, rec, kept, _ = _live(root, 0.05, hold_reference=hold_reference)
    if hold_reference:
        assert kept >= 8  # the odometry caught up on them from F0 (tracking every second one while behind)
        assert rec.of(SessionEnded)[0].summary["frames_skipped"] > 0
    else:  # no frame was left out: the live attempt is the replay of the sequence itself
        _same(att.result, replay_sequence(open_sequence(root), Pipeline.from_config(PipelineConfig()),
                                          controller=FAST_CONTROLLER, trigger="frame",
                                          trigger_frame=att.result.trigger_frame))
    _same(att.result, _replay(att.frames, att.result.trigger_frame))  # the replay of what the loop reported
    # every frame the loop took was reported once, in order; the attempt's frames are F0 and its approach
    idx = [e.frame.index for e in rec.of(FrameProcessed)]
    assert idx == sorted(set(idx))
    assert [f.index for f in att.frames] == [p.index for p in att.result.poses]


@pytest.mark.parametrize("emg_lag_s", [0.0, 0.05])
def test_the_emg_trigger_takes_the_frame_a_replay_of_the_emg_takes(analytic_seq, tmp_path, emg_lag_s):
    """F0 is the first frame captured at or after the trigger sample, also when the samples arrive later
    than the frames (a frame waits up to ``emg_wait_s`` for the samples of its time)."""
    root, _, _ = analytic_seq
    seq_dir = tmp_path / "seq"
    shutil.copytree(root, seq_dir)
    t_rel = 0.115  # between frames 3 (0.1 s) and 4 (0.133 s): F0 = 4
    env = cocontraction_at(t_rel)
    t = np.arange(0.01, 1.3, 0.01)
    write_emg_csv(seq_dir / "emg.csv", np.array([[ti, *env(ti)] for ti in t]))
    att, _, _, _ = _live(seq_dir, t_rel, hold_reference=False, emg_lag_s=emg_lag_s)
    off = replay_sequence(open_sequence(seq_dir), Pipeline.from_config(PipelineConfig()),
                          controller=FAST_CONTROLLER, trigger="emg", emg_detector=CoContractionDetector())
    assert att.result.trigger_frame == off.trigger_frame == 4
    _same(att.result, off)
