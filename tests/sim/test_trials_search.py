"""A byogg trial whose trigger frame gives no grasp: the pipeline tries later approach frames as the reference
(``search_every_frames``) and the hand grasps in the same attempt; without the search the attempt ends."""

from __future__ import annotations

import os

import pytest

os.environ.setdefault("MUJOCO_GL", "egl")
pytest.importorskip("mujoco")

from byogg.pipeline import StageSpec  # noqa: E402
from byogg.sim.trials import (  # noqa: E402
    PipelineSettings,
    RetryConfig,
    StudyConfig,
    StudySettings,
    TrialConfig,
    plan_trials,
    run_trial,
)


@pytest.mark.slow
def test_a_later_reference_grasps_where_the_trigger_frame_gave_none():
    """Trial 28 of the seed-0 study (small box, `tiny` depth): the trigger frame's D0 gives no grasp in its three
    cloud samples. With the default search the second frame tried gives grasps and the box is held in the first
    attempt; with the search off that attempt ends ``no_grasps``."""
    spec = plan_trials(5, 6, StudySettings().objects, 0)[27]
    assert spec.trial == 28 and spec.object == "small_box"
    tiny = StageSpec("tiny")
    found = run_trial(spec, StudyConfig(pipeline=PipelineSettings(depth=tiny)))
    assert found.outcome == "success" and found.attempts == 1, found
    assert found.searches >= 1 and found.n_grasps > 0  # searches > 0: the trigger frame gave none
    off = run_trial(
        spec,
        StudyConfig(
            pipeline=PipelineSettings(depth=tiny, search_every_frames=0),
            trial=TrialConfig(retry=RetryConfig(max_attempts=1)),
        ),
    )
    assert off.failure_reason == "no_grasps" and off.searches == 0 and off.n_grasps == 0, off
    assert off.t_trigger_s == found.t_trigger_s  # the same trigger, the same frame
