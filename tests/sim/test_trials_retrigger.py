"""Further attempts by a new reach: the byogg user's new trigger (``trial.retry.byogg = "retrigger"``: the
controller ends its run, the user takes the hand back for a new reach drawn where the target is now, and the
pipeline starts again) and the SSC user's re-reach (``trial.retry.ssc = "rereach"``: the wrist set again for the
new reach)."""

from __future__ import annotations

import math
import os

import numpy as np
import pytest

os.environ.setdefault("MUJOCO_GL", "egl")
pytest.importorskip("mujoco")

from byogg.errors import ConfigError  # noqa: E402
from byogg.geometry.camera import HANNES_640x480  # noqa: E402
from byogg.geometry.se3 import so3_exp  # noqa: E402
from byogg.sim.trials import (  # noqa: E402
    RetryConfig,
    StudyConfig,
    StudySettings,
    TrialConfig,
    TrialSpec,
    plan_trials,
    run_trial,
)
from byogg.sim.trials.world import World  # noqa: E402

K_SMALL = HANNES_640x480.scaled(320, 240)


def test_retry_settings_are_validated():
    cfg = RetryConfig()
    assert (cfg.byogg, cfg.ssc) == ("retrigger", "rereach")  # every second attempt from a new reach
    for bad in ({"byogg": "again"}, {"ssc": "retrigger"}, {"lift_m": -0.01}, {"lift_m": 0.5}):
        with pytest.raises(ConfigError, match=rf"^trial\.retry\.{next(iter(bad))}: expected "):
            RetryConfig(**bad)


def _study(method: str, **retry) -> StudyConfig:
    return StudyConfig(study=StudySettings(method=method), trial=TrialConfig(retry=RetryConfig(**retry)))


@pytest.mark.slow
def test_resettle_takes_a_tipped_target_as_its_new_rest_and_reach_draws_leave_the_world_as_it_was():
    """A bottle laid on its side: ``resettle`` takes its new pose (rest pose ``moved``, the judge's lift
    reference lower), and a new reach drawn to it leaves every position, velocity and the forearm untouched."""
    import mujoco

    cfg = StudyConfig(study=StudySettings(objects=("mustard_bottle",)), trial=TrialConfig(camera=K_SMALL))
    w = World(
        TrialSpec(trial=1, subject=0, session_index=0, object="mustard_bottle", seed=3), cfg, record=False
    )
    try:
        m, d, o = w.scene.model, w.scene.data, w.target
        adr = int(m.jnt_qposadr[m.body_jntadr[o.body_id]])
        R = so3_exp(np.array([math.pi / 2, 0.0, 0.0])) @ o.T_mj_obj[:3, :3]
        q = np.zeros(4)
        mujoco.mju_mat2Quat(q, R.ravel())
        d.qpos[adr + 2] = w.scene.table_top_z_m + 0.04  # lying on the table, about
        d.qpos[adr + 3 : adr + 7] = q
        mujoco.mj_forward(m, d)
        z_before = w.rest_com_z
        w.resettle()
        assert o.rest_pose == "moved"
        np.testing.assert_allclose(o.T_mj_obj[:3, :3], R, atol=1e-6)
        assert w.rest_com_z < z_before - 0.02  # a lying bottle's centre is lower: the judge lifts from there
        qpos, qvel, F = d.qpos.copy(), d.qvel.copy(), w.sim.forearm()
        plan, path = w.draw_reach()
        assert path.shape[1:] == (4, 4) and len(path) == len(plan.T_mj_cam)
        assert np.array_equal(d.qpos, qpos) and np.array_equal(d.qvel, qvel)
        np.testing.assert_allclose(w.sim.forearm(), F, atol=1e-9)
    finally:
        w.close()


def _rewrap_and_new_reach(index: int, obj: str, method: str, key: str, new: str):
    """Study trial ``index + 1`` of the seed-0 plan run with the re-wrap and with a new reach; the re-wrap's two
    attempts are checked to fail; returns ``(spec, rewrap row, new-reach row)``."""
    spec = plan_trials(5, 6, StudySettings().objects, 0)[index]
    assert spec.trial == index + 1 and spec.object == obj
    rewrap = run_trial(spec, _study(method, **{key: "rewrap"}))
    assert rewrap.failure_reason == "judge: not_lifted" and rewrap.attempts == 2, rewrap
    again = run_trial(spec, _study(method, **{key: new}))
    assert again.outcome == "success" and again.attempts == 2, again
    assert again.attempt_failures == "judge: not_lifted"
    return spec, rewrap, again


@pytest.mark.slow
def test_a_failed_lift_is_followed_by_a_new_trigger():
    """Trial 86 of the seed-0 study (small box, sensor depth): the first grasp does not lift the box. Re-wrapping
    the same wrist fails again; a new trigger from a new reach holds it, later on the same trial clock, with the
    first attempt's failure in ``attempt_failures``. With one attempt allowed the two users are the same."""
    spec, rewrap, again = _rewrap_and_new_reach(85, "small_box", "byogg", "byogg", "retrigger")
    assert again.t_trigger_s == rewrap.t_trigger_s  # the first attempt is the same
    assert again.total_time_s > 2 * 2.0 + 5.0  # two t_grasp waits and the controller's hold before the home
    once = run_trial(spec, _study("byogg", byogg="retrigger", max_attempts=1))
    once_rw = run_trial(spec, _study("byogg", byogg="rewrap", max_attempts=1))
    assert once.failure_reason == once_rw.failure_reason == "judge: not_lifted"
    assert once.total_time_s == once_rw.total_time_s and once.attempt_failures == ""


@pytest.mark.slow
def test_an_ssc_user_reaches_again_and_sets_the_wrist_again():
    """Trial 18 of the seed-0 study (baseball, CC-SSC): both of the re-wrap's attempts fail; a new reach, with the
    wrist set again for it, holds the ball, on the same trial clock."""
    _, rewrap, again = _rewrap_and_new_reach(17, "baseball", "cc-ssc", "ssc", "rereach")
    assert again.start_s == rewrap.start_s
    assert again.total_time_s > rewrap.total_time_s  # a new reach and the switches take longer than a re-wrap
