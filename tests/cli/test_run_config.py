"""`byogg run/demo/eval pipeline`: the run configuration as data (--config, --set, OUT/config.toml) and --out
checked before any work."""

import json

import pytest
import tomllib

import byogg.cli.demo_cmd
import byogg.cli.eval_units
import byogg.cli.run_cmd
import byogg.run.replay
from byogg.cli.main import main
from byogg.errors import InputError
from byogg.pipeline import Pipeline
from byogg.run.config import RunConfig
from byogg.run.replay import run_to_dir


def _same_run(a, b):
    ra, rb = (json.loads((d / "result.json").read_text()) for d in (a, b))
    ra.pop("timings_ms"), rb.pop("timings_ms")
    assert ra == rb
    for f in ("grasps.json", "trajectory.txt"):
        assert (a / f).read_bytes() == (b / f).read_bytes(), f


def test_config_toml_runs_the_same_again(analytic_seq, tmp_path):
    root, _, _ = analytic_seq
    out, again = tmp_path / "out", tmp_path / "again"
    args = ["--seed", "5", "--trigger-frame", "2", "--set", "pipeline.selection.trigger_distance_m=0.06",
            "--set", "pipeline.cloud.n_points=8000", "--set", "pipeline.grasps.params.max_grasps=300"]
    assert main(["run", str(root), "--out", str(out), *args]) == 0
    doc = tomllib.loads((out / "config.toml").read_text())
    p = doc["pipeline"]
    assert p["seed"] == 5 and p["selection"]["trigger_distance_m"] == 0.06 and p["cloud"]["n_points"] == 8000
    assert p["grasps"]["params"]["max_grasps"] == 300 and p["grasps"]["params"]["friction_coef"] == 0.4
    assert doc["trigger"]["frame"] == 2 and doc["controller"]["t_grasp_s"] == 2.0
    assert main(["run", str(root), "--config", str(out / "config.toml"), "--out", str(again)]) == 0
    _same_run(out, again)
    assert (again / "config.toml").read_text() == (out / "config.toml").read_text()
    res = json.loads((out / "result.json").read_text())
    assert res["trigger_frame"] == 2 and res["status"] == "grasped"


def test_old_layout_is_a_one_line_error_naming_the_new_place(small_seq, tmp_path, capsys):
    f = tmp_path / "run.toml"
    f.write_text('[depth]\nname = "tiny"\n')
    assert main(["run", str(small_seq), "--config", str(f), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err == [f"byogg: error: {f}: [depth]: unknown table; stage tables live under [pipeline], "
                   "e.g. [pipeline.depth]"]
    assert main(["run", str(small_seq), "--out", str(tmp_path / "out"), "--set", "pipeline.seed=x"]) == 2
    assert "pipeline.seed: expected an integer" in capsys.readouterr().err
    assert not (tmp_path / "out").exists()


def _no_work(monkeypatch):
    def work(*args, **kwargs):
        raise AssertionError("work started before --out was checked")

    monkeypatch.setattr(Pipeline, "from_config", work)
    monkeypatch.setattr(byogg.run.replay, "open_sequence", work)
    for mod in (byogg.cli.run_cmd, byogg.cli.demo_cmd, byogg.cli.eval_units):
        monkeypatch.setattr(mod, "run_to_dir", work)
    monkeypatch.setattr(byogg.cli.demo_cmd, "generate_sequence", work)


@pytest.mark.parametrize("command", ["run", "demo", "eval pipeline"])
@pytest.mark.parametrize("where", ["below_a_file", "a_file"])
def test_bad_out_is_one_line_exit_2_before_any_work(small_seq, tmp_path, capsys, monkeypatch, command, where):
    blocker = tmp_path / "file.txt"
    blocker.write_text("x")
    out = blocker / "out" if where == "below_a_file" else blocker
    _no_work(monkeypatch)
    args = {"run": ["run", str(small_seq)], "demo": ["demo", "--sequence", str(small_seq)],
            "eval pipeline": ["eval", "pipeline", str(small_seq)]}[command]
    assert main([*args, "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith(f"byogg: error: --out {out}: "), err
    assert ("is a file" if where == "below_a_file" else "an existing file") in err[0]
    assert blocker.read_text() == "x"


def test_run_to_dir_checks_out_before_any_work(small_seq, tmp_path, monkeypatch):
    (tmp_path / "file.txt").write_text("x")
    _no_work(monkeypatch)
    with pytest.raises(InputError, match="is a file"):
        run_to_dir(small_seq, tmp_path / "file.txt" / "out", RunConfig())


def test_eval_pipeline_writes_the_config(analytic_seq, tmp_path):
    root, _, _ = analytic_seq
    out = tmp_path / "eval"
    assert main(["eval", "pipeline", str(root), "--out", str(out), "--set", "pipeline.seed=2"]) == 0
    top = tomllib.loads((out / "config.toml").read_text())
    assert top["pipeline"]["seed"] == 2
    assert tomllib.loads((out / root.name / "config.toml").read_text()) == top
    assert json.loads((out / "report.json").read_text())["components"]["depth"] == "sensor"
