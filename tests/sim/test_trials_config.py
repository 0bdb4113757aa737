"""The study config: nested tables whose defaults are the documented operating point, one-line errors for
unknown keys, dotted overrides, and the resolved table that reproduces a study."""

from __future__ import annotations

import dataclasses

import pytest
import tomllib

from byogg.components import registries
from byogg.control.emg import CoContractionConfig
from byogg.errors import ConfigError
from byogg.geometry.camera import HANNES_640x480
from byogg.io.toml import to_table, toml_text
from byogg.pipeline import StageSpec
from byogg.sim.hannes_mjcf import HannesMjcfConfig
from byogg.sim.judge import JudgeConfig
from byogg.sim.objects import PAPER_OBJECTS
from byogg.sim.scene import SceneConfig
from byogg.sim.ssc import SscConfig
from byogg.sim.trials import (
    ByoggConfig,
    PipelineSettings,
    RetryConfig,
    StudyConfig,
    StudySettings,
    TrialConfig,
    UserConfig,
    load_study_config,
    study_config_from_table,
    study_table,
)
from byogg.sim.trials.config import COMPONENT_STAGES, stage_spec

# every setting of the trials with its value at the documented operating point, by its key in the study config
OPERATING_POINT = {
    "study.method": "byogg",
    "study.objects": PAPER_OBJECTS,
    "study.clutter": 1,
    "study.seed": 0,
    "pipeline.depth": StageSpec("sensor"),
    "pipeline.grasps": StageSpec("antipodal"),
    "pipeline.odometry": StageSpec("anchored"),
    "pipeline.hand": StageSpec("hannes"),
    "pipeline.grasp_attempts": 3,
    "pipeline.search_every_frames": 10,
    "pipeline.trigger_distance_m": 0.08,
    "pipeline.prefer_executable": True,
    "pipeline.grasps_see_the_hand": False,
    "trial.camera": HANNES_640x480,
    "trial.max_trial_s": 90.0,
    "trial.right_hand_fold_wps": True,
    "trial.user.standoff_m": (0.05, 0.08),
    "trial.user.max_reach_draws": 40,
    "trial.user.wrap_depth_m": 0.09,
    "trial.user.wrap_push_m": 0.0,
    "trial.user.wrap_backoff_m": 0.05,
    "trial.user.stop_force_n": 2.0,
    "trial.user.target_stop_force_n": 6.0,
    "trial.user.max_forearm_turn_deg": 75.0,
    "trial.user.max_forearm_twist_deg": 30.0,
    "trial.user.close_raise_step_m": 0.0015,
    "trial.user.close_raise_max_m": 0.04,
    "trial.byogg.t_grasp_s": 2.0,
    "trial.byogg.max_wait_s": 1.5,
    "trial.byogg.creep_m": 0.03,
    "trial.byogg.user_corrects_depth": True,
    "trial.retry.max_attempts": 2,
    "trial.retry.byogg": "retrigger",
    "trial.retry.ssc": "rereach",
    "trial.retry.clearance": 1.5,
    "trial.retry.lift_m": 0.10,
    "trial.ssc": SscConfig(),
    "trial.scene": SceneConfig(texture_px=128, structure_texture_px=256, shadow_px=512),
    "trial.hand": HannesMjcfConfig(),
    "trial.judge": JudgeConfig(),
    "trial.cocontraction": CoContractionConfig(),
}


def _get(cfg, key: str):
    for part in key.split("."):
        cfg = getattr(cfg, part)
    return cfg


def _leaves(obj, prefix: str = "") -> set[str]:
    out = set()
    for f in dataclasses.fields(obj):
        v = getattr(obj, f.name)
        key = f"{prefix}{f.name}"
        nested = dataclasses.is_dataclass(v) and type(v) in (
            PipelineSettings, StudySettings, TrialConfig, UserConfig, ByoggConfig, RetryConfig
        )  # fmt: skip
        out |= _leaves(v, key + ".") if nested else {key}
    return out


def test_the_defaults_are_the_operating_point():
    cfg = StudyConfig()
    for key, value in OPERATING_POINT.items():
        assert _get(cfg, key) == value, key
    # every setting is listed above (subjects, trials per object and workers do not change a trial)
    assert _leaves(cfg) - {"study.subjects", "study.trials_per_object", "study.workers"} == set(
        OPERATING_POINT
    )


def test_unknown_keys_are_one_line_errors_naming_the_valid_ones():
    with pytest.raises(
        ConfigError, match=r"^trial\.retry: unknown key\(s\) \['byog'\]; valid: \['max_attempts'"
    ):
        study_config_from_table({"trial": {"retry": {"byog": "rewrap"}}})
    with pytest.raises(ConfigError, match=r"^study config: unknown key\(s\) \['depth'\]; valid: \['study', "):
        study_config_from_table({"depth": {"name": "tiny"}})
    with pytest.raises(ConfigError, match=r"^trial\.user: expected a table, got 3$"):
        study_config_from_table({"trial": {"user": 3}})
    with pytest.raises(ConfigError, match=r"^pipeline\.depth: unknown key\(s\) \['weights'\]"):
        study_config_from_table({"pipeline": {"depth": {"name": "tiny", "weights": "x.onnx"}}})
    with pytest.raises(ConfigError, match=r"^study\.method: expected one of"):
        study_config_from_table({"study": {"method": "ssc"}})


@pytest.mark.parametrize(
    "key, bad",
    [
        ("trial.retry.max_attempts", 0),
        ("trial.retry.max_attempts", 6),
        ("trial.retry.max_attempts", 1.5),
        ("trial.retry.clearance", 0.5),
        ("trial.retry.byogg", "again"),
        ("trial.retry.ssc", "retrigger"),
        ("trial.byogg.creep_m", -0.01),
        ("trial.byogg.creep_m", 0.2),
        ("trial.user.max_reach_draws", 0),
        ("trial.ssc.reach_fraction", 0.1),
        ("pipeline.grasp_attempts", 0),
        ("pipeline.search_every_frames", -1),
        ("pipeline.search_every_frames", True),
        ("study.clutter", 9),
        ("study.objects", ["no_such_object"]),
        ("study.objects", []),
        ("study.subjects", 0),
        ("study.seed", -1),
    ],
)
def test_bad_values_are_errors_naming_the_key(key, bad):
    table: dict = {}
    *parents, leaf = key.split(".")
    node = table
    for p in parents:
        node = node.setdefault(p, {})
    node[leaf] = bad
    what = key.replace("trial.ssc.", "ssc.")  # SscConfig's own prefix
    with pytest.raises(ConfigError, match="^" + what.replace(".", r"\.") + ": expected "):
        study_config_from_table(table)


def test_overrides_set_nested_keys_and_the_ssc_switch_follows_the_method():
    cfg = load_study_config(
        overrides=["trial.retry.byogg=rewrap", "study.method=b-ssc", "pipeline.depth.params.max_depth_m=1.5"]
    )
    assert cfg.trial.retry.byogg == "rewrap" and cfg.trial.retry.max_attempts == 2
    assert cfg.trial.ssc.switch == "button" and cfg.study.method == "b-ssc"
    assert cfg.pipeline.depth == StageSpec("sensor", {"max_depth_m": 1.5})
    assert cfg.trial.scene.texture_px == 128  # the trials' scene default, not SceneConfig's
    assert load_study_config(overrides=["trial.scene.shadow_px=256"]).trial.scene.texture_px == 128
    with pytest.raises(ConfigError, match=r"^--set: trial\.ssc\.switch: expected 'button', set by study\.method"):
        load_study_config(overrides=["study.method=b-ssc", "trial.ssc.switch=cc"])


def test_a_missing_file_is_a_one_line_error(tmp_path):
    with pytest.raises(ConfigError, match="config file not found"):
        load_study_config(tmp_path / "none.toml")
    (tmp_path / "bad.toml").write_text("[study\n")
    with pytest.raises(ConfigError, match="not valid TOML"):
        load_study_config(tmp_path / "bad.toml")


@pytest.mark.parametrize("method", ["byogg", "b-ssc"])
def test_the_resolved_table_is_complete_and_reproduces_the_study(method):
    cfg = StudyConfig(
        study=StudySettings(method=method),
        pipeline=PipelineSettings(depth=StageSpec("tiny", {"guide_radius_px": 2}), grasps_see_the_hand=True),
    )
    table = tomllib.loads(toml_text(study_table(cfg)))  # as written and read back
    again = study_config_from_table(table)
    assert again.study == cfg.study and again.trial == cfg.trial
    regs = registries()
    for stage in COMPONENT_STAGES:
        a, b = stage_spec(cfg, stage), stage_spec(again, stage)
        conf = regs[stage].make_config(a.name, a.params)
        assert a.name == b.name and regs[stage].make_config(b.name, b.params) == conf, stage
        assert set(table["pipeline"][stage]["params"]) == {  # every parameter, resolved (None: TOML has none)
            f.name for f in dataclasses.fields(conf) if getattr(conf, f.name) is not None
        }
    assert tomllib.loads(toml_text(study_table(again))) == table  # a fixed point
    assert table["pipeline"]["hand"]["params"]["right_hand_fold_wps"] is True


def test_every_registered_components_parameters_survive_the_file():
    """Each component's default config, written to TOML and read back, is the same config (nested dataclasses,
    tuples and all)."""
    regs = registries()
    for stage in COMPONENT_STAGES:
        for name in regs[stage].names():
            conf = regs[stage].make_config(name, {})
            if conf is None:
                continue
            params = tomllib.loads(toml_text({"p": to_table(conf)}))["p"]
            cfg = study_config_from_table({"pipeline": {stage: {"name": name, "params": params}}})
            spec = getattr(cfg.pipeline, stage)
            assert regs[stage].make_config(name, spec.params) == conf, (stage, name)
