"""Pipeline: the per-frame budget (``frame_budget_ms``) keeps a search's try and a catch-up off the frame, gives
the odometry its deadline, and counts what it deferred, skipped or ran past."""

from __future__ import annotations

import threading
import time

import numpy as np
import pytest

from byogg.errors import ConfigError
from byogg.geometry.camera import Intrinsics
from byogg.geometry.se3 import make_T, so3_exp
from byogg.hand.hannes import HannesHand
from byogg.io.sequence import SequenceWriter, open_sequence
from byogg.pipeline import DeadlineOdometry, Pipeline, PipelineConfig
from byogg.pointcloud import CloudConfig
from byogg.run.config import run_config_from_dict, run_config_table
from byogg.run.replay import replay_sequence
from byogg.types import DepthMap, GraspSet, OdometryResult, RgbFrame

K = Intrinsics(fx=100.0, fy=100.0, cx=16.0, cy=12.0, width_px=32, height_px=24)


def _frame(i: int) -> RgbFrame:
    return RgbFrame(image_rgb_u8=np.zeros((24, 32, 3), np.uint8), intrinsics=K, timestamp_s=i / 30, index=i)


def T_true(i: int) -> np.ndarray:
    """The camera of frame ``i`` in F0."""
    return make_T(so3_exp(np.array([0.0, 0.02 * i, 0.0])), np.array([0.005 * i, 0.0, 0.01 * i]))


class FindsOnFrame:
    """One grasp on frames with index >= ``first_frame`` (the frame its depth came from); records them."""

    def __init__(self, first_frame: int) -> None:
        self.first_frame, self.frames, self.current = first_frame, [], 0

    def generate(self, cloud, *, rng):  # noqa: ANN001
        n = 1 if self.current >= self.first_frame else 0
        self.frames.append(self.current)
        return GraspSet(contacts_m=np.tile([0.01, 0.02, 0.25], (n, 1)), approaches=np.tile([0.0, 0.0, 1.0], (n, 1)),
                        baselines=np.tile([1.0, 0.0, 0.0], (n, 1)), widths_m=np.full(n, 0.05), scores=np.full(n, 0.5))


class Depth:
    def __init__(self, gen: FindsOnFrame) -> None:
        self.gen = gen

    def predict(self, frame: RgbFrame) -> DepthMap:
        self.gen.current = frame.index
        return DepthMap.from_raw(np.full((24, 32), 0.5, np.float32), frame.intrinsics)


class TrueOdometry:
    """The true pose of each frame relative to the frame it was started on; the starts and, per start, the updates."""

    def __init__(self) -> None:
        self.starts: list[int] = []
        self.updates: dict[int, list[int]] = {}

    def start(self, frame0, depth0):  # noqa: ANN001
        self.starts.append(frame0.index)
        self.updates[frame0.index] = []
        return OdometryResult(T_world_cam=np.eye(4), tracking_ok=True, timestamp_s=frame0.timestamp_s)

    def update(self, frame):  # noqa: ANN001
        self.updates[self.starts[-1]].append(frame.index)
        T = np.linalg.inv(T_true(self.starts[-1])) @ T_true(frame.index)
        return OdometryResult(T_world_cam=T, tracking_ok=True, timestamp_s=frame.timestamp_s, index=frame.index)

    def reset(self) -> None:
        self.starts = []


class SlowFinder(FindsOnFrame):
    """:class:`FindsOnFrame` that takes ``seconds`` per call and notes calls that overlap."""

    def __init__(self, first_frame: int, seconds: float) -> None:
        super().__init__(first_frame)
        self.seconds, self.running, self.overlapped = seconds, 0, False
        self._lock = threading.Lock()

    def generate(self, cloud, *, rng):  # noqa: ANN001
        with self._lock:
            self.running += 1
            self.overlapped |= self.running > 1
        time.sleep(self.seconds)
        try:
            return super().generate(cloud, rng=rng)
        finally:
            with self._lock:
                self.running -= 1


class SlowOdometry(TrueOdometry):
    def __init__(self, seconds: float) -> None:
        super().__init__()
        self.seconds = seconds

    def update(self, frame):  # noqa: ANN001
        time.sleep(self.seconds)
        return super().update(frame)


class DeadlineSpy(TrueOdometry):
    """A :class:`DeadlineOdometry`: records the deadlines it is given."""

    def __init__(self) -> None:
        super().__init__()
        self.deadlines: list[tuple[float, float]] = []  # (deadline, time of the call)

    def update_by(self, frame, deadline_s):  # noqa: ANN001
        self.deadlines.append((deadline_s, time.perf_counter()))
        return self.update(frame)


def _pipe(gen, odo, *, every: int, budget_ms: float) -> Pipeline:  # noqa: ANN001
    return Pipeline(depth=Depth(gen), grasps=gen, odometry=odo, hand=HannesHand(), cloud=CloudConfig(n_points=100),
                    grasp_attempts=1, search_every_frames=every, frame_budget_ms=budget_ms)


def test_a_slow_try_runs_off_the_frame_and_its_grasps_count_once_it_has_finished():
    gen, odo = SlowFinder(first_frame=3, seconds=0.3), TrueOdometry()
    pipe = _pipe(gen, odo, every=3, budget_ms=50.0)
    pipe.on_trigger(_frame(0))  # the trigger's own try is not bounded: 0.3 s
    steps, wall = {}, {}
    for i in range(1, 80):
        t0 = time.perf_counter()
        steps[i] = pipe.track(_frame(i))
        wall[i] = time.perf_counter() - t0
        if steps[i].new_reference:
            break
        time.sleep(0.01)
    adopted = next(i for i, s in steps.items() if s.new_reference)
    # tried at frame 3 (it finds grasps there), on the search thread: no frame waited for its 0.3 s
    assert gen.frames == [0, 3] and max(wall.values()) < 0.2
    deferred = [i for i, s in steps.items() if s.search_deferred]
    assert deferred == list(range(6, adopted))  # due at frame 6 (3 frames after it), still computing until then
    assert pipe.budget_counts()["search_frames_deferred"] == len(deferred) > 0
    assert pipe.reference.frame.index == 3 and odo.starts == [0, 3]
    np.testing.assert_allclose(steps[adopted].odometry.T_world_cam, T_true(adopted), atol=1e-12)


def test_without_a_budget_the_try_stalls_its_frame():
    gen, odo = SlowFinder(first_frame=3, seconds=0.3), TrueOdometry()
    pipe = _pipe(gen, odo, every=3, budget_ms=0.0)
    pipe.on_trigger(_frame(0))
    wall = []
    for i in range(1, 7):
        t0 = time.perf_counter()
        st = pipe.track(_frame(i))
        wall.append(time.perf_counter() - t0)
    assert wall[2] >= 0.3 and st.new_reference  # frame 3 computes the try; frame 6 adopts it, none deferred
    assert pipe.budget_counts() == {"frames_over_budget": 0, "search_frames_deferred": 0, "catchup_frames_skipped": 0}


def test_the_catch_up_takes_the_frames_the_budget_affords_the_newest_last():
    gen, odo = FindsOnFrame(first_frame=2), SlowOdometry(seconds=0.03)
    pipe = _pipe(gen, odo, every=8, budget_ms=50.0)
    pipe.on_trigger(_frame(0))
    steps = [pipe.track(_frame(i)) for i in range(1, 11)]
    assert not any(s.new_reference for s in steps)  # tried at frame 8 (every 8th): its 8 frames run to 16
    steps += [pipe.track(_frame(i)) for i in range(11, 17)]
    st = steps[-1]
    assert st.new_reference and pipe.reference.frame.index == 8
    # 8 frames came while it computed (9-16); each update takes 30 ms of the 50: only the newest is tracked
    assert odo.updates[8] == [16] and st.catchup_skipped == 7
    assert pipe.budget_counts()["catchup_frames_skipped"] == 7
    np.testing.assert_allclose(st.odometry.T_world_cam, T_true(16), atol=1e-12)
    assert st.over_budget  # its own update and the one catching up: 60 ms


def test_frames_past_the_budget_are_counted_and_the_odometry_gets_the_deadline():
    gen = FindsOnFrame(first_frame=0)
    pipe = _pipe(gen, SlowOdometry(seconds=0.02), every=3, budget_ms=5.0)
    pipe.on_trigger(_frame(0))
    steps = [pipe.track(_frame(i)) for i in range(1, 5)]
    assert all(s.over_budget for s in steps) and pipe.budget_counts()["frames_over_budget"] == 4
    spy = DeadlineSpy()
    assert isinstance(spy, DeadlineOdometry) and not isinstance(TrueOdometry(), DeadlineOdometry)
    pipe = _pipe(gen, spy, every=3, budget_ms=40.0)
    pipe.on_trigger(_frame(0))
    t0 = time.perf_counter()
    st = pipe.track(_frame(1))
    (deadline, called), = spy.deadlines
    assert t0 + 0.04 <= deadline <= called + 0.04 and not st.over_budget
    pipe = _pipe(gen, DeadlineSpy(), every=3, budget_ms=0.0)  # no budget: a plain update
    pipe.on_trigger(_frame(0))
    pipe.track(_frame(1))
    assert pipe.odometry.deadlines == []


def test_a_new_trigger_waits_for_the_try_in_flight_and_drops_it():
    gen, odo = SlowFinder(first_frame=3, seconds=0.2), TrueOdometry()
    pipe = _pipe(gen, odo, every=3, budget_ms=50.0)
    pipe.on_trigger(_frame(0))
    for i in range(1, 5):
        pipe.track(_frame(i))  # the try of frame 3 is computing
    pipe.on_trigger(_frame(0))  # a new attempt: no two generate calls at once, and the try is gone
    assert not gen.overlapped and pipe.awaiting_grasps and pipe.searches == 0
    steps = [pipe.track(_frame(i)) for i in range(1, 6)]
    assert not any(s.new_reference for s in steps) and pipe.reference.frame.index == 0


def test_the_counts_are_in_the_run_timings(tmp_path):
    with SequenceWriter(tmp_path / "seq", K, fps=30) as w:
        for _ in range(6):
            w.add(np.zeros((24, 32, 3), np.uint8))
    seq = open_sequence(tmp_path / "seq")
    gen = FindsOnFrame(first_frame=100)  # never a grasp: every step is a search step
    res = replay_sequence(seq, _pipe(gen, SlowOdometry(seconds=0.02), every=2, budget_ms=5.0))
    assert res.timings_ms["frames_over_budget"] == 5  # frames 1-5, each 20 ms of odometry
    assert res.timings_ms["search_frames_deferred"] >= 0 and res.timings_ms["catchup_frames_skipped"] == 0
    res = replay_sequence(seq, _pipe(gen, TrueOdometry(), every=2, budget_ms=0.0))
    assert res.timings_ms["frames_over_budget"] == 0


def test_config():
    assert PipelineConfig().frame_budget_ms == 0.0
    cfg = run_config_from_dict({"pipeline": {"frame_budget_ms": 33.3}})
    assert cfg.pipeline.frame_budget_ms == 33.3 and run_config_table(cfg)["pipeline"]["frame_budget_ms"] == 33.3
    assert Pipeline.from_config(cfg.pipeline).frame_budget_ms == 33.3
    for bad in (-1.0, float("nan"), float("inf"), "3", True):
        with pytest.raises(ConfigError, match="frame_budget_ms"):
            run_config_from_dict({"pipeline": {"frame_budget_ms": bad}})
