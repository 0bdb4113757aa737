"""The run configuration document: nested tables, the errors of a bad or old-layout file, --set, the complete table."""

from pathlib import Path

import pytest
import tomllib

import byogg.run.config
from byogg.cli.run_cmd import build_run_config
from byogg.components import registries
from byogg.depth.tiny import TinyDepthConfig
from byogg.errors import ConfigError, UnknownComponentError
from byogg.io.toml import toml_text
from byogg.pipeline import PipelineConfig, StageSpec
from byogg.run.config import (
    RunConfig,
    TriggerSpec,
    load_run_config,
    override_components,
    run_config_from_dict,
    run_config_table,
    stage_specs,
)

FULL = """
[pipeline]
seed = 3
search_every_frames = 5
[pipeline.depth]
name = "tiny"
params = { guide_radius_px = 4 }
[pipeline.grasps]
name = "antipodal"
params = { max_grasps = 300, depth_steps_m = [0.0, 0.02] }
[pipeline.selection]
trigger_distance_m = 0.08
[controller]
t_grasp_s = 1.5
[trigger]
source = "emg"
name = "open_hold"
params = { hold_s = 0.4 }
"""


def test_full_config(tmp_path):
    p = tmp_path / "run.toml"
    p.write_text(FULL)
    cfg = load_run_config(p)
    pc = cfg.pipeline
    assert pc.seed == 3 and pc.search_every_frames == 5 and pc.grasp_attempts == 3
    assert pc.selection.trigger_distance_m == 0.08 and pc.cloud == PipelineConfig().cloud
    assert pc.depth == StageSpec("tiny", {"guide_radius_px": 4})
    assert pc.grasps.params == {"max_grasps": 300, "depth_steps_m": (0.0, 0.02)}  # arrays as the config's tuples
    assert pc.odometry == StageSpec("anchored") and pc.hand == StageSpec("hannes")
    assert cfg.controller.t_grasp_s == 1.5
    assert cfg.trigger == TriggerSpec("open_hold", {"hold_s": 0.4}, source="emg", frame=0)


@pytest.mark.parametrize(
    "text, match",
    [
        ("[selection]\n", r"^.*run.toml: \[selection\]: unknown table; stage tables live under \[pipeline\], "
                          r"e.g. \[pipeline.selection\]$"),
        ("[depth]\nname = 'tiny'\n", r"\[depth\]: unknown table; .* e.g. \[pipeline.depth\]"),
        ("seed = 3\n", r"seed: unknown key; it lives under \[pipeline\] \(pipeline.seed\)"),
        ("[selction]\n", r"selction: unknown key; valid: \[pipeline\], \[controller\], \[trigger\]"),
        ("[pipeline.selction]\n", r"\[pipeline\]: unknown key\(s\) \['selction'\]"),
        ("[pipeline.selection]\ntrigger_dist = 1\n", r"\[pipeline.selection\]: unknown key"),
        ("[pipeline.selection]\ntrigger_distance_m = -1\n", "trigger_distance_m"),
        ("[pipeline.depth]\nnam = 'x'\n", r"\[pipeline.depth\]: unknown key"),
        ("[pipeline.depth]\nname = 'tiny'\nparams = { guide_radius = 4 }\n", r"\[pipeline.depth\]: .*guide_radius"),
        ("[pipeline]\nseed = 'a'\n", "pipeline.seed: expected an integer"),
        ("[pipeline]\ngrasp_attempts = 0\n", "grasp_attempts"),
        ("[trigger]\nsource = 'button'\n", "trigger.source: expected one of"),
        ("[trigger]\nframe = -1\n", "trigger.frame: expected an integer >= 0"),
        ("[trigger]\nparams = { hold = 1 }\n", r"\[trigger\]: .*hold"),
        ("[pipeline.selection\n", "not valid TOML"),
    ],
)
def test_bad_config_is_one_line_naming_the_key(tmp_path, text, match):
    p = tmp_path / "run.toml"
    p.write_text(text)
    with pytest.raises(ConfigError, match=match) as e:
        load_run_config(p)
    assert "\n" not in str(e.value) and str(p) in str(e.value)


def test_unknown_component_lists_the_valid_names():
    with pytest.raises(UnknownComponentError, match="unknown grasps component 'nope'; valid names: antipodal"):
        run_config_from_dict({"pipeline": {"grasps": {"name": "nope"}}})


def test_set_overrides_any_key_after_the_file_and_the_options(tmp_path):
    p = tmp_path / "run.toml"
    p.write_text(FULL)
    cfg = load_run_config(p, ["pipeline.selection.trigger_distance_m=0.06", "controller.hold_s=2"])
    assert cfg.pipeline.selection.trigger_distance_m == 0.06 and cfg.controller.hold_s == 2
    cfg = build_run_config(p, "tiny", None, None, 7, overrides=["pipeline.depth.params.guide_radius_px=2"])
    assert cfg.pipeline.seed == 7 and cfg.pipeline.depth == StageSpec("tiny", {"guide_radius_px": 2})
    # another component than the file's drops the file's parameters; --set then reaches the new one
    cfg = build_run_config(p, "sensor", None, None, None, overrides=["pipeline.depth.params.max_depth_m=1.5"])
    assert cfg.pipeline.depth == StageSpec("sensor", {"max_depth_m": 1.5})
    cfg = build_run_config(None, trigger_frame=4)
    assert (cfg.trigger.source, cfg.trigger.frame) == ("frame", 4)
    assert build_run_config(p).trigger.source == "emg" and build_run_config(p, trigger="frame").trigger.source == "frame"
    with pytest.raises(ConfigError, match=r"^--set: \[pipeline.selection\]: unknown key"):
        build_run_config(None, overrides=["pipeline.selection.nope=1"])
    with pytest.raises(ConfigError, match="with --set: .*trigger_distance_m"):
        build_run_config(p, overrides=["pipeline.selection.trigger_distance_m=-1"])


def test_the_complete_table_has_every_field_and_loads_back_to_the_same():
    cfg = run_config_from_dict(tomllib.loads(FULL))
    table = run_config_table(cfg)
    assert table["pipeline"]["depth"]["params"]["guide_radius_px"] == 4
    assert table["pipeline"]["depth"]["params"]["max_depth_m"] == TinyDepthConfig().max_depth_m  # a default
    assert table["pipeline"]["grasps"]["params"]["gripper"]["max_width_m"] == 0.08  # a nested config
    assert set(table["pipeline"]) == {"seed", "grasp_attempts", "search_every_frames", "frame_budget_ms", "depth", "grasps",
                                      "odometry", "hand", "cloud", "selection"}
    assert table["trigger"]["params"]["hold_s"] == 0.4 and table["trigger"]["source"] == "emg"
    again = run_config_from_dict(tomllib.loads(toml_text(table)))
    assert run_config_table(again) == table
    # built from the complete table, every component's config is the one the short file gave
    for stage, reg in registries().items():
        a, b = getattr(cfg.pipeline, stage), getattr(again.pipeline, stage)
        assert reg.make_config(a.name, a.params) == reg.make_config(b.name, b.params)
    assert again.controller == cfg.controller and again.pipeline.selection == cfg.pipeline.selection
    default = run_config_table(RunConfig())["trigger"]
    assert set(default) == {"source", "frame", "name", "params"} and default["params"]["threshold_norm"] == 2.5


def test_stage_specs_and_component_names_for_other_documents():
    table = {"depth": {"name": "tiny", "params": {"guide_radius_px": 4}}, "other": 1}
    specs = stage_specs(table, where="trial.pipeline")
    assert specs["depth"] == StageSpec("tiny", {"guide_radius_px": 4}) and specs["hand"] == StageSpec("hannes")
    assert set(specs) == {"depth", "grasps", "odometry", "hand"}
    with pytest.raises(ConfigError, match=r"^\[trial.pipeline.grasps\]: unknown key"):
        stage_specs({"grasps": {"nme": "x"}}, where="trial.pipeline")
    kept = override_components(table, {"depth": "tiny", "grasps": None})
    assert kept["depth"]["params"] == {"guide_radius_px": 4} and "grasps" not in kept
    assert override_components(table, {"depth": "sensor"})["depth"] == {"name": "sensor"}
    assert table["depth"]["name"] == "tiny"  # a copy


def test_the_documented_examples_load():
    doc = byogg.run.config.__doc__.split("```toml\n", 1)[1].split("```", 1)[0]
    cfg = run_config_from_dict(tomllib.loads(doc))
    assert cfg.pipeline.depth == StageSpec("sensor", {"max_depth_m": 2.0}) and cfg.trigger.params == {"threshold_norm": 2.5}
    cfg = load_run_config(Path(__file__).resolve().parents[2] / "examples" / "run.toml")
    assert cfg.pipeline.depth.name == "tiny" and cfg.controller.hold_s == 5.0 and cfg.trigger.source == "frame"
