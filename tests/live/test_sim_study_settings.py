"""``byogg live --trials N`` with the sim components takes the study's pipeline, trigger and controller for every
run key the user left unset (so that its decisions are the study's), and every key the user set wins."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

from byogg.control import ControllerConfig
from byogg.errors import ConfigError
from byogg.io.toml import to_table
from byogg.live.config import build_live_config
from byogg.live.sim import SimWorldConfig, live_study
from byogg.live.sim.study import study_controller_config, study_run_config
from byogg.run.config import RunConfig, run_config_table
from byogg.sim.trials.byogg_trial import ByoggTrial
from byogg.sim.trials.result import TrialSpec
from byogg.sim.users import make_subject

SIM = {"camera": "sim", "emg": "sim", "hand": "sim"}


def _table(run: RunConfig) -> dict:
    table = run_config_table(run)
    table["trigger"].pop("frame")
    return table


def test_trials_take_the_study_pipeline_trigger_and_controller():
    cfg = build_live_config(**SIM, trials=2)
    study = live_study(SimWorldConfig(trials=2))
    tc = study.trial
    run = cfg.run
    assert _table(run) == _table(study_run_config(study))  # the whole resolved document
    # the settings the study's GSR depends on, one by one
    p = run.pipeline
    assert (p.depth.name, p.grasps.name, p.odometry.name, p.hand.name) == ("sensor", "antipodal", "anchored", "hannes")
    assert p.selection.trigger_distance_m == pytest.approx(0.08)
    assert p.hand.params["right_hand_fold_wps"] is tc.right_hand_fold_wps
    assert run.trigger.name == "cocontraction" and run.trigger.source == "emg"
    assert dict(run.trigger.params) == to_table(tc.cocontraction)
    c = run.controller
    assert c.t_grasp_s == 2.0 and c.thumb_preshape == "pinch"
    assert c.hold_s >= tc.judge.lift_s + tc.judge.hold_s + 2.5
    assert all(cfg.live.camera.params["trials"] == 2 for _ in SIM)
    # without --trials the live defaults stay (another trigger distance and hold)
    plain = build_live_config(**SIM).run
    assert plain.pipeline.selection.trigger_distance_m != p.selection.trigger_distance_m
    assert plain.controller.hold_s < tc.judge.lift_s + tc.judge.hold_s + 2.5


def test_the_study_of_the_sim_components_params():
    """The world's study overrides (the same for the three components) reach the adopted settings."""
    sets = [f'live.{k}.params.overrides=["trial.byogg.t_grasp_s=1.5", "trial.judge.hold_s=4.0", '
            f'"pipeline.trigger_distance_m=0.07"]' for k in SIM]
    cfg = build_live_config(**SIM, trials=1, overrides=sets)
    assert cfg.run.controller.t_grasp_s == 1.5 and cfg.run.controller.hold_s == pytest.approx(0.8 + 4.0 + 2.5)
    assert cfg.run.pipeline.selection.trigger_distance_m == pytest.approx(0.07)


def test_explicit_settings_win(tmp_path):
    lab = tmp_path / "lab.toml"
    lab.write_text("[controller]\nhold_s = 9.0\n[pipeline.hand.params]\nright_hand_fold_wps = false\n")
    cfg = build_live_config(lab, **SIM, seed=4, trials=2, overrides=[
        "pipeline.selection.trigger_distance_m=0.05", 'trigger.name="open_hold"'])
    study = study_run_config(live_study(SimWorldConfig(trials=2)))
    run = cfg.run
    assert run.controller.hold_s == 9.0 and run.pipeline.seed == 4
    assert run.pipeline.selection.trigger_distance_m == 0.05
    assert run.pipeline.hand.params["right_hand_fold_wps"] is False
    assert run.trigger.name == "open_hold" and dict(run.trigger.params) == {}  # open_hold's own defaults
    # the keys the user did not set are still the study's
    assert run.controller.approach_timeout_s == study.controller.approach_timeout_s
    assert run.pipeline.hand.params["home_wfe_cmd"] == 50
    assert run.pipeline.selection.prefer_executable == study.pipeline.selection.prefer_executable


def test_a_component_the_user_names_drops_the_studys_params():
    cfg = build_live_config(**SIM, trials=1, depth="tiny")
    assert cfg.run.pipeline.depth.name == "tiny" and "min_valid_fraction" not in cfg.run.pipeline.depth.params


def test_trials_need_a_sim_component():
    with pytest.raises(ConfigError, match="--trials: expected the sim camera"):
        build_live_config(camera="folder", emg="keyboard", trials=3)


def test_the_controller_is_the_one_the_study_builds():
    """study_controller_config is what ByoggTrial gives its controller (the study's own code), for the default
    study and for one whose judge holds longer than the live default hold."""
    for overrides in ((), ("trial.judge.hold_s=4.0", "trial.byogg.t_grasp_s=1.0")):
        study = live_study(SimWorldConfig(overrides=overrides))
        world = SimpleNamespace(cfg=study, sim=object(), subject=make_subject(0, 0), rng_user=np.random.default_rng(0))
        trial = ByoggTrial(world, TrialSpec(1, 0, 0, study.study.objects[0], 0), res=None, pipe=None)
        assert trial.ctl.config == study_controller_config(study)
        assert trial.ctl.config != ControllerConfig()
        assert trial.ctl.trigger_detector.config == study.trial.cocontraction
