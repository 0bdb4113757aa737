"""``byogg sim trials``: the study from one TOML file (``--config``), dotted overrides (``--set``), the common
flags, ``OUT/config.toml`` that reproduces the study, and one-line errors before any work."""

from __future__ import annotations

import csv
import shutil

import pytest
import tomllib
from click.testing import CliRunner

from byogg.cli.main import cli, main
from byogg.cli.sim_cmd import study_table_from_options
from byogg.depth.tiny import DEFAULT_WEIGHTS
from byogg.errors import ConfigError
from byogg.geometry.camera import HANNES_640x480
from byogg.io.toml import to_table, write_toml
from byogg.sim.trials import BYOGG_RETRIES, SSC_RETRIES

BASE = ["sim", "trials", "--subjects", "1", "--trials-per-object", "1", "--workers", "1", "--no-progress"]
K_SMALL = to_table(HANNES_640x480.scaled(320, 240))
NONE = {"depth": None, "grasps": None, "odometry": None}


def _rows(path) -> list[dict]:
    with open(path) as f:
        rows = list(csv.DictReader(f))
    for r in rows:
        r.pop("wall_s")
    return rows


def test_help_lists_the_flags_and_the_set_keys():
    out = " ".join(CliRunner().invoke(cli, ["sim", "trials", "--help"]).output.split())
    for flag in ("--config", "--set", "--method", "--subjects", "--trials-per-object", "--seed", "--objects",
                 "--workers", "--out", "--depth", "--grasps", "--odometry", "--no-progress", "--video"):  # fmt: skip
        assert flag in out, flag
    for key in ("study.clutter", "trial.retry.max_attempts", "trial.retry.byogg", "trial.retry.ssc",
                "pipeline.grasp_attempts", "pipeline.search_every_frames", "pipeline.prefer_executable",
                "pipeline.grasps_see_the_hand", "pipeline.hand.params.wrist_plan", "trial.right_hand_fold_wps",
                "trial.byogg.user_corrects_depth"):  # fmt: skip
        assert key in out, key
    for choice in BYOGG_RETRIES + SSC_RETRIES:
        assert choice in out
    for gone in ("--max-attempts", "--byogg-retry", "--wrist-plan", "--clutter", "--grasp-attempts"):
        assert gone not in out  # experiment switches are keys of the config


def test_the_file_then_the_flags_then_each_set(tmp_path):
    f = tmp_path / "study.toml"
    f.write_text(
        '[study]\nmethod = "b-ssc"\nsubjects = 3\n'
        '[pipeline.depth]\nname = "tiny"\nparams = { guide_radius_px = 4 }\n'
        "[pipeline.grasps]\nparams = { max_grasps = 50 }\n"
    )
    t = study_table_from_options(
        f, {"subjects": 2, "seed": None}, NONE, ("study.subjects=4", "trial.retry.ssc=rewrap")
    )
    assert t["study"] == {"method": "b-ssc", "subjects": 4}
    assert t["pipeline"]["depth"] == {"name": "tiny", "params": {"guide_radius_px": 4}}
    assert t["trial"] == {"retry": {"ssc": "rewrap"}}
    # the same name on the command line keeps the file's parameters, another name drops them
    t = study_table_from_options(f, {}, {**NONE, "depth": "tiny", "grasps": "antipodal"}, ())
    assert t["pipeline"]["depth"]["params"] == {"guide_radius_px": 4}
    assert t["pipeline"]["grasps"] == {"params": {"max_grasps": 50}, "name": "antipodal"}
    t = study_table_from_options(f, {}, {**NONE, "depth": "sensor"}, ())
    assert t["pipeline"]["depth"] == {"name": "sensor"}
    with pytest.raises(ConfigError, match="not found"):
        study_table_from_options(tmp_path / "none.toml", {}, NONE, ())
    with pytest.raises(ConfigError, match="KEY=VALUE"):
        study_table_from_options(None, {}, NONE, ("trial.retry.byogg",))


@pytest.mark.parametrize(
    "args, words",
    [
        (
            ["--method", "b-ssc", "--set", "trial.retry.byog=rewrap"],
            ("trial.retry: unknown key(s) ['byog']", "valid"),
        ),
        (["--method", "b-ssc", "--set", "trial.retry.byogg=again"], ("trial.retry.byogg: expected one of",)),
        (
            [
                "--method",
                "byogg",
                "--set",
                "pipeline.depth.name=tiny",
                "--set",
                "pipeline.depth.params.guide_radius=4",
            ],
            ("unknown parameter", "guide_radius"),
        ),  # fmt: skip
        (
            [
                "--method",
                "byogg",
                "--depth",
                "tiny",
                "--set",
                'pipeline.depth.params.weights="no/such/model.onnx"',
            ],
            ("no/such/model.onnx", "not found"),
        ),  # fmt: skip
    ],
)
def test_bad_settings_are_one_line_errors_before_any_work(tmp_path, capsys, args, words):
    assert main(BASE + args + ["--out", str(tmp_path / "run")]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and all(w in err for w in words), err
    assert not (tmp_path / "run").exists()


def test_a_missing_study_key_and_a_bad_out_are_errors_before_any_work(tmp_path, capsys):
    r = CliRunner().invoke(
        cli, ["sim", "trials", "--subjects", "1", "--trials-per-object", "1", "--out", str(tmp_path / "r")]
    )
    assert r.exit_code == 2 and "--method" in r.output and "study.method" in r.output
    (tmp_path / "file").write_text("x")
    assert main(BASE + ["--method", "b-ssc", "--out", str(tmp_path / "file" / "run")]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "--out" in err and "is a file" in err, err


@pytest.mark.slow
def test_config_toml_reproduces_the_study(tmp_path):
    """A two-trial byogg study (small camera) and its OUT/config.toml run again: the same rows."""
    pytest.importorskip("mujoco")
    f = tmp_path / "study.toml"
    write_toml(f, {"study": {"objects": ["baseball", "small_box"]}, "trial": {"camera": K_SMALL}})
    out = tmp_path / "run"
    args = ["--method", "byogg", "--config", str(f), "--set", "trial.retry.max_attempts=1"]
    r = CliRunner().invoke(cli, BASE + args + ["--out", str(out)])
    assert r.exit_code == 0, r.output
    saved = tomllib.loads((out / "config.toml").read_text())
    assert saved["trial"]["retry"]["max_attempts"] == 1 and saved["study"]["objects"] == [
        "baseball",
        "small_box",
    ]
    assert saved["pipeline"]["grasps"]["params"]["max_grasps"] == 200  # resolved to the component's default
    assert saved["trial"]["camera"] == K_SMALL and saved["study"]["workers"] == 1
    r = CliRunner().invoke(cli, ["sim", "trials", "--config", str(out / "config.toml"), "--no-progress"]
                           + ["--out", str(tmp_path / "again")])  # fmt: skip
    assert r.exit_code == 0, r.output
    assert _rows(out / "trials.csv") == _rows(tmp_path / "again" / "trials.csv")
    assert len(_rows(out / "trials.csv")) == 2


@pytest.mark.slow
def test_a_study_with_ones_own_depth_weights(tmp_path):
    pytest.importorskip("mujoco")
    w = tmp_path / "my_depth.onnx"
    shutil.copy(DEFAULT_WEIGHTS, w)
    f = tmp_path / "c.toml"
    f.write_text(f'[pipeline.depth]\nname = "tiny"\nparams = {{ weights = "{w}" }}\n')
    out = tmp_path / "run"
    r = CliRunner().invoke(
        cli, BASE + ["--method", "byogg", "--config", str(f), "--objects", "baseball", "--out", str(out)]
    )
    assert r.exit_code == 0, r.output
    rows = list(csv.DictReader((out / "trials.csv").open()))
    assert len(rows) == 1 and rows[0]["depth"] == "tiny" and rows[0]["outcome"] in ("success", "fail")
    assert tomllib.loads((out / "config.toml").read_text())["pipeline"]["depth"]["params"]["weights"] == str(
        w
    )
