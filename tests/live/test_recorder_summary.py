"""session.json's figures from a session's events, against values computed by hand."""

from __future__ import annotations

import numpy as np
import pytest

from byogg import __version__
from byogg.geometry.camera import Intrinsics
from byogg.live.events import (
    AttemptEnded,
    CommandSent,
    FrameProcessed,
    SafeState,
    SessionEnded,
    SessionStarted,
)
from byogg.live.session_summary import SessionSummary, percentiles_ms, summarize_session
from byogg.run.result import RunResult
from byogg.types import ControllerState, RgbFrame

K = Intrinsics(fx=10.0, fy=10.0, cx=1.5, cy=1.5, width_px=4, height_px=4)
T0 = 50.0


def _frame(index, received_s, processed_s, dropped_total):
    f = RgbFrame(image_rgb_u8=np.zeros((4, 4, 3), np.uint8), intrinsics=K, timestamp_s=received_s - 0.001, index=index)
    return FrameProcessed(frame=f, received_s=received_s, processed_s=processed_s, state=ControllerState.IDLE,
                          dropped_total=dropped_total)


def _result(status, trigger, grasp, selected):
    return RunResult(status=status, trigger_frame=trigger, grasp_frame=grasp, reference=None, poses=[],
                     selected=selected, command=None, timings_ms={}, components={})


def _events():
    ev = [SessionStarted(t_s=T0, components={"camera": "sim"}, config={"pipeline": {"seed": 1}},
                         intrinsics_K_px=K.K_px, size_wh=(4, 4), fps=30.0)]
    # loop times 1, 2, 3, 4, 10 ms; the camera dropped 0, 0, 1, 3, 3 frames by then
    for k, (ms, dropped) in enumerate(zip([1, 2, 3, 4, 10], [0, 0, 1, 3, 3], strict=True)):
        t = T0 + 0.1 * (k + 1)
        ev.append(_frame(k + dropped, t, t + ms / 1000.0, dropped))
    ev += [
        CommandSent(t_s=T0 + 0.30, op="send", capture_s=T0 + 0.28),  # 20 ms
        CommandSent(t_s=T0 + 0.50, op="send", capture_s=T0 + 0.46),  # 40 ms
        CommandSent(t_s=T0 + 0.60, op="go_home"),  # timer-driven: no latency
        SafeState(t_s=T0 + 0.70, reason="camera_stall", detail="no frame for 0.5 s", detected_s=T0 + 0.68),
        AttemptEnded(t_s=T0 + 0.65, attempt=1, result=_result("grasped", 3, 7, 12)),
        AttemptEnded(t_s=T0 + 0.80, attempt=2, result=_result("no_grasps", 7, None, None)),
        SafeState(t_s=T0 + 0.90, reason="stopped"),
        SessionEnded(t_s=T0 + 1.0, summary={"frames": "the loop's", "trials": 2}),
    ]
    return ev


def test_percentiles_interpolate_linearly():
    assert percentiles_ms([1.0, 2.0, 3.0, 4.0, 10.0]) == {"p50": 3.0, "p99": 9.76}  # 4 + 0.96 * 6
    assert percentiles_ms([20.0, 40.0]) == {"p50": 30.0, "p99": 39.8}  # 20 + 0.99 * 20
    assert percentiles_ms([7.0]) == {"p50": 7.0, "p99": 7.0}
    assert percentiles_ms([]) == {"p50": None, "p99": None}


def test_the_summary_by_hand():
    s = summarize_session(_events())
    assert s["version"] == __version__ and s["ended"] and s["fps"] == 30.0
    assert s["duration_s"] == pytest.approx(1.0)
    assert s["loop_ms"] == pytest.approx({"p50": 3.0, "p99": 9.76})
    assert s["capture_to_command_ms"] == pytest.approx({"p50": 30.0, "p99": 39.8})
    assert s["frames"] == {"received": 8, "processed": 5, "dropped": 3}
    assert s["commands"] == {"send": 2, "go_home": 1}
    assert s["safe_states"] == [
        {"t_s": pytest.approx(0.70), "reason": "camera_stall", "detail": "no frame for 0.5 s",
         "detected_s": pytest.approx(0.68), "reaction_ms": pytest.approx(20.0)},
        {"t_s": pytest.approx(0.90), "reason": "stopped", "detail": "", "detected_s": None, "reaction_ms": None},
    ]
    assert s["attempts"] == [
        {"attempt": 1, "t_s": pytest.approx(0.65), "status": "grasped", "trigger_frame": 3, "grasp_frame": 7,
         "selected": 12, "n_grasps": 0},
        {"attempt": 2, "t_s": pytest.approx(0.80), "status": "no_grasps", "trigger_frame": 7, "grasp_frame": None,
         "selected": None, "n_grasps": 0},
    ]
    assert s["components"] == {"camera": "sim"} and s["config"] == {"pipeline": {"seed": 1}}
    assert s["trials"] == 2 and s["frames"]["processed"] == 5  # the loop's keys add, never replace


def test_the_attempts_in_the_recordings_frame_numbers():
    recorded = {3: 2, 7: 5}.get
    a1, a2 = summarize_session(_events(), frame_index=recorded)["attempts"]
    assert (a1["trigger_frame"], a1["grasp_frame"], a1["camera_trigger_frame"], a1["camera_grasp_frame"]) == (2, 5, 3, 7)
    assert (a2["trigger_frame"], a2["camera_trigger_frame"], a2["grasp_frame"]) == (5, 7, None)


def test_an_empty_or_unfinished_session():
    s = SessionSummary().result()
    assert s["loop_ms"] == {"p50": None, "p99": None} and s["frames"] == {"received": 0, "processed": 0, "dropped": 0}
    assert not s["ended"] and s["attempts"] == [] and s["duration_s"] is None
    s = summarize_session(_events()[:3])
    assert not s["ended"] and s["frames"]["processed"] == 2 and s["duration_s"] == pytest.approx(0.202)
