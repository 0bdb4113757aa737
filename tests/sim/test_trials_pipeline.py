"""What byogg's pipeline gets from a study's ``[pipeline]`` and ``[trial]`` tables."""

from __future__ import annotations

import pytest

from byogg.errors import ConfigError
from byogg.hand.hannes import HannesHand
from byogg.pipeline import StageSpec
from byogg.sim.hannes_mjcf import HannesMjcfConfig, open_hand_envelope_m
from byogg.sim.trials import PipelineSettings, StudyConfig, StudySettings, TrialConfig
from byogg.sim.trials.components import build_pipeline, pipeline_config


def _pipe(**settings) -> StudyConfig:
    return StudyConfig(pipeline=PipelineSettings(**settings))


def test_defaults_are_the_operating_point():
    pc = pipeline_config(StudyConfig())
    assert (pc.depth, pc.grasps, pc.odometry) == (
        StageSpec("sensor"),
        StageSpec("antipodal"),
        StageSpec("anchored"),
    )
    assert pc.hand == StageSpec("hannes", {"right_hand_fold_wps": True})
    assert (pc.grasp_attempts, pc.search_every_frames, pc.seed) == (3, 10, 0)
    assert pc.selection.trigger_distance_m == 0.08 and pc.selection.prefer_executable is True


def test_the_pipeline_gets_its_settings():
    pipe = build_pipeline(StudyConfig())
    assert pipe.hand.config.wrist_plan == "camera" and pipe.hand.config.right_hand_fold_wps is True
    assert pipe.grasps.cfg.hand_envelope_m == ()  # default: the Panda boxes alone
    pc = pipeline_config(
        _pipe(grasp_attempts=1, search_every_frames=0, trigger_distance_m=0.05, prefer_executable=False)
    )
    assert (pc.grasp_attempts, pc.search_every_frames) == (1, 0)
    assert pc.selection.trigger_distance_m == 0.05 and pc.selection.prefer_executable is False
    swing = build_pipeline(_pipe(hand=StageSpec("hannes", {"wrist_plan": "forearm_swing"})))
    assert swing.hand.config.wrist_plan == "forearm_swing"


def test_the_right_hand_rule_is_the_simulated_hands():
    off = StudyConfig(trial=TrialConfig(right_hand_fold_wps=False))
    assert build_pipeline(off).hand.config.right_hand_fold_wps is False
    with pytest.raises(ConfigError, match=r"^pipeline\.hand\.params\.right_hand_fold_wps: expected trial\."):
        StudyConfig(pipeline=PipelineSettings(hand=StageSpec("hannes", {"right_hand_fold_wps": False})))


def test_component_parameters_are_checked_and_reach_the_pipeline():
    with pytest.raises(ConfigError, match="unknown parameter"):
        _pipe(depth=StageSpec("tiny", {"guide_radius": 4}))
    with pytest.raises(ConfigError, match="guide_radius_px"):
        _pipe(depth=StageSpec("tiny", {"guide_radius_px": -1}))
    with pytest.raises(ConfigError, match="wrist_plan"):
        _pipe(hand=StageSpec("hannes", {"wrist_plan": "shoulder"}))
    with pytest.raises(Exception, match="valid names"):
        _pipe(grasps=StageSpec("no_such_generator"))
    a = build_pipeline(_pipe(depth=StageSpec("tiny", {"guide_radius_px": 4})))
    b = build_pipeline(_pipe(depth=StageSpec("tiny")))
    assert a.depth.cfg.guide_radius_px == 4 and b.depth.cfg.guide_radius_px == 0


def test_the_ssc_methods_check_the_pipeline_table_too():
    """An SSC study does not use the pipeline, but a typo in its table is still a typo."""
    with pytest.raises(ConfigError, match="unknown parameter"):
        StudyConfig(
            study=StudySettings(method="b-ssc"),
            pipeline=PipelineSettings(depth=StageSpec("sensor", {"x": 1})),
        )


def test_the_generator_gets_the_measured_envelope_when_asked():
    pytest.importorskip("mujoco")
    env = open_hand_envelope_m(HannesHand(), HannesMjcfConfig())
    assert build_pipeline(_pipe(grasps_see_the_hand=True)).grasps.cfg.hand_envelope_m == env
    # a wider simulated hand gives a wider envelope
    wide = TrialConfig(hand=HannesMjcfConfig(finger_lengths_m=(0.056, 0.040)))
    cfg = StudyConfig(pipeline=PipelineSettings(grasps_see_the_hand=True), trial=wide)
    assert pipeline_config(cfg).grasps.params["hand_envelope_m"][0] > env[0] + 0.01
    with pytest.raises(ConfigError, match="hand_envelope_m"):
        _pipe(
            grasps_see_the_hand=True,
            grasps=StageSpec("antipodal", {"hand_envelope_m": (0.1, 0.05, -0.06, 0.01)}),
        )
    with pytest.raises(ConfigError, match=r"^pipeline\.grasps_see_the_hand: expected a bool"):
        _pipe(grasps_see_the_hand="yes")
