"""``anchored`` within a per-frame time budget (``update_by``): the pose is solved as always, the upkeep that
does not fit waits for a later frame (at most MAX_WAIT_FRAMES in a row) and is counted; with time to spare it
is ``update`` exactly."""

from __future__ import annotations

import time

import numpy as np

from byogg.odometry import AnchoredConfig, AnchoredOdometry
from byogg.odometry.anchored.budget import MAX_WAIT_FRAMES, StepBudget
from byogg.odometry.anchored.relocalise import KeyframeMap
from byogg.pipeline import DeadlineOdometry
from byogg.types import RgbFrame


def _track(seq, deadline_in_s: float | None):
    vo = AnchoredOdometry(AnchoredConfig(keyframe_min_tracks=250))  # keyframes often on this short sequence
    out = [vo.start(seq.frames[0], seq.depth0)]
    stats = [vo.last_stats]
    for f in seq.frames[1:]:
        out.append(vo.update(f) if deadline_in_s is None else vo.update_by(f, time.perf_counter() + deadline_in_s))
        stats.append(vo.last_stats)
    return vo, out, stats


def test_is_a_deadline_odometry():
    assert isinstance(AnchoredOdometry(), DeadlineOdometry)


def test_with_time_to_spare_the_same_as_update(seq_qvga):
    _, plain, s_plain = _track(seq_qvga, None)
    vo, timed, s_timed = _track(seq_qvga, 100.0)
    np.testing.assert_array_equal([r.T_world_cam for r in plain], [r.T_world_cam for r in timed])
    assert [s.n_added for s in s_plain] == [s.n_added for s in s_timed]
    assert sum(s.n_added > 0 for s in s_timed[1:]) >= 3  # keyframes were taken
    assert vo.deferred_counts == {} and all(s.deferred == () for s in s_timed)


def test_past_the_deadline_keyframes_wait_and_are_counted(seq_qvga):
    _, plain, s_plain = _track(seq_qvga, None)
    vo, late, s_late = _track(seq_qvga, -1.0)  # every frame already late
    waited = ["keyframe" in s.deferred for s in s_late]
    assert sum(waited) >= 3 and vo.deferred_counts["keyframe"] == sum(waited)
    runs = "".join("w" if w else "." for w in waited).split(".")
    assert max(len(r) for r in runs) <= MAX_WAIT_FRAMES  # spread over frames, never dropped
    assert 0 < sum(s.n_added > 0 for s in s_late[1:]) < sum(s.n_added > 0 for s in s_plain[1:])
    k = waited.index(True)
    assert late[k].tracking_ok and s_late[k].n_added == 0  # the pose itself is never cut; the upkeep waited
    np.testing.assert_array_equal(late[k].T_world_cam, plain[k].T_world_cam)  # the same up to the first deferral
    assert all(r.tracking_ok for r in late)


def test_a_lost_frame_past_the_deadline_defers_the_relocalisation(seq_qvga, monkeypatch):
    calls = []
    real = KeyframeMap.relocalise
    monkeypatch.setattr(KeyframeMap, "relocalise", lambda self, gray, K: calls.append(1) or real(self, gray, K))
    K = seq_qvga.intrinsics
    blank = [RgbFrame(image_rgb_u8=np.full((240, 320, 3), 128, np.uint8), intrinsics=K, timestamp_s=k / 30, index=k)
             for k in range(1, 5)]
    vo = AnchoredOdometry()
    vo.start(seq_qvga.frames[0], seq_qvga.depth0)
    deferred = []
    for f in blank:
        assert not vo.update_by(f, time.perf_counter() - 1.0).tracking_ok
        deferred.append(vo.last_stats.deferred)
    # lost frames 1-4 all try the map without a budget; late, two wait, the third tries, the fourth waits
    assert deferred == [("relocalise",), ("relocalise",), (), ("relocalise",)]
    assert calls == [1] and vo.deferred_counts == {"relocalise": 3}
    vo.update(blank[0])  # without a budget it tries
    assert calls == [1, 1]


def test_step_budget_defers_a_step_that_costs_more_than_the_time_left():
    b = StepBudget()
    assert b.allows("keyframe")  # no deadline
    b.begin(time.perf_counter() + 10.0)
    with b.timed("keyframe"):
        time.sleep(0.02)
    assert b.allows("keyframe")  # 10 s left for a 20 ms step
    b.begin(time.perf_counter() + 0.005)
    assert not b.allows("keyframe") and b.allows("relocalise")  # 5 ms left: the 20 ms step waits, an unknown one runs
    assert b.deferred == ["keyframe"] and b.counts["keyframe"] == 1
    assert b.allows("keyframe", urgent=True)  # an urgent step never waits
    late = [b.begin(time.perf_counter() - 1.0) or b.allows("keyframe") for _ in range(7)]
    assert late == [False, False, True, False, False, True, False]  # at most MAX_WAIT_FRAMES (2) in a row
    b.begin(None)
    assert b.allows("keyframe") and b.deferred == []
