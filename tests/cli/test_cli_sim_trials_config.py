"""``byogg sim trials --config``: a study with component parameters (e.g. one's own depth weights)."""

from __future__ import annotations

import csv
import json
import shutil

import pytest
from click.testing import CliRunner

from byogg.cli.main import cli, main
from byogg.cli.sim_cmd import _trial_components
from byogg.depth.tiny import DEFAULT_WEIGHTS
from byogg.errors import ConfigError
from byogg.sim.trials import TrialConfig, _pipeline

BASE = ["sim", "trials", "--method", "byogg", "--subjects", "1", "--trials-per-object", "1"]


def test_components_from_the_file_and_the_command_line(tmp_path):
    f = tmp_path / "c.toml"
    f.write_text(
        '[depth]\nname = "tiny"\nparams = { guide_radius_px = 4 }\n[grasps]\nparams = { max_grasps = 50 }\n'
    )
    st = _trial_components(f, {"depth": None, "grasps": None, "odometry": None})
    assert (st["depth"].name, dict(st["depth"].params)) == ("tiny", {"guide_radius_px": 4})
    assert (st["grasps"].name, dict(st["grasps"].params)) == ("antipodal", {"max_grasps": 50})
    assert (st["odometry"].name, dict(st["odometry"].params)) == ("anchored", {})
    # the same name on the command line keeps the file's parameters, another name drops them
    assert dict(_trial_components(f, {"depth": "tiny", "grasps": None, "odometry": None})["depth"].params)
    assert _trial_components(f, {"depth": "sensor", "grasps": None, "odometry": None})["depth"].params == {}
    assert (
        _trial_components(None, {"depth": None, "grasps": None, "odometry": None})["depth"].name == "sensor"
    )
    (tmp_path / "bad.toml").write_text("[cloud]\nn_points = 100\n")
    with pytest.raises(ConfigError, match=r"only the \[depth\].*cloud"):
        _trial_components(tmp_path / "bad.toml", {"depth": None, "grasps": None, "odometry": None})
    with pytest.raises(ConfigError, match="not found"):
        _trial_components(tmp_path / "none.toml", {"depth": None, "grasps": None, "odometry": None})


def test_trial_config_checks_the_parameters_and_the_pipeline_gets_them():
    with pytest.raises(ConfigError, match="unknown parameter"):
        TrialConfig(depth="tiny", depth_params={"guide_radius": 4})
    with pytest.raises(ConfigError, match="guide_radius_px"):
        TrialConfig(depth="tiny", depth_params={"guide_radius_px": -1})
    with pytest.raises(ConfigError, match="hand_envelope_m"):
        TrialConfig(grasps_see_the_hand=True, grasps_params={"hand_envelope_m": (0.1, 0.05, -0.06, 0.01)})
    TrialConfig(method="b-ssc", depth_params={"anything": 1})  # the SSC users have no components
    a = _pipeline(TrialConfig(depth="tiny", depth_params={"guide_radius_px": 4}))
    b = _pipeline(TrialConfig(depth="tiny"))
    assert a is not b
    assert a.depth.cfg.guide_radius_px == 4 and b.depth.cfg.guide_radius_px == 0


def test_bad_parameter_in_the_file_is_a_one_line_error(tmp_path, capsys):
    f = tmp_path / "c.toml"
    for params, words in (
        ('{ weights = "no/such/model.onnx" }', ("no/such/model.onnx", "not found")),
        ("{ guide_radius = 4 }", ("unknown parameter", "guide_radius")),
    ):
        f.write_text(f'[depth]\nname = "tiny"\nparams = {params}\n')
        assert main(BASE + ["--config", str(f), "--out", str(tmp_path / "run")]) == 2
        err = capsys.readouterr().err.strip()
        assert len(err.splitlines()) == 1 and all(w in err for w in words), err
        assert not (tmp_path / "run").exists()


def test_a_study_with_ones_own_depth_weights(tmp_path):
    w = tmp_path / "my_depth.onnx"
    shutil.copy(DEFAULT_WEIGHTS, w)
    f = tmp_path / "c.toml"
    f.write_text(f'[depth]\nname = "tiny"\nparams = {{ weights = "{w}" }}\n')
    out = tmp_path / "run"
    r = CliRunner().invoke(
        cli, BASE + ["--config", str(f), "--objects", "baseball", "--workers", "1", "--out", str(out)]
    )
    assert r.exit_code == 0, r.output
    rows = list(csv.DictReader((out / "trials.csv").open()))
    assert len(rows) == 1 and rows[0]["depth"] == "tiny" and rows[0]["outcome"] in ("success", "fail")
    assert json.loads((out / "config.json").read_text())["config"]["depth_params"] == {"weights": str(w)}


def test_grasp_attempts_reach_the_pipeline(tmp_path):
    assert _pipeline(TrialConfig()).grasp_attempts == 3
    assert _pipeline(TrialConfig(grasp_attempts=1)).grasp_attempts == 1
    with pytest.raises(ConfigError, match="grasp-attempts"):
        TrialConfig(grasp_attempts=0)
    r = CliRunner().invoke(cli, ["sim", "trials", "--help"])
    assert "--grasp-attempts" in r.output
    r = CliRunner().invoke(cli, BASE + ["--grasp-attempts", "0", "--out", str(tmp_path / "run")])
    assert r.exit_code == 2 and "--grasp-attempts" in r.output


def test_search_every_frames_reaches_the_pipeline(tmp_path):
    assert _pipeline(TrialConfig()).search_every_frames == TrialConfig().search_every_frames == 10
    assert _pipeline(TrialConfig(search_every_frames=0)).search_every_frames == 0
    for bad in (-1, 2.5, True):
        with pytest.raises(ConfigError, match="search-every-frames"):
            TrialConfig(search_every_frames=bad)
    r = CliRunner().invoke(cli, ["sim", "trials", "--help"])
    assert "--search-every-frames" in r.output and "[default: 10" in " ".join(r.output.split())
    r = CliRunner().invoke(cli, BASE + ["--search-every-frames", "-1", "--out", str(tmp_path / "run")])
    assert r.exit_code == 2 and "--search-every-frames" in r.output and not (tmp_path / "run").exists()
