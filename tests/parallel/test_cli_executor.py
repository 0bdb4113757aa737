"""The executor options of the CLI: ``--executor ray`` starts its own loopback cluster; bad combinations exit 2."""

from __future__ import annotations

import pytest

from byogg.cli.main import main

pytest.importorskip("mujoco")  # conftest.py sets the environment that keeps the cluster on 127.0.0.1


def _files(root) -> dict[str, bytes]:
    return {p.relative_to(root).as_posix(): p.read_bytes() for p in sorted(root.rglob("*")) if p.is_file()}


def test_synth_depth_dataset_ray_cluster_of_its_own(tmp_path):
    ray = pytest.importorskip("ray")
    if ray.is_initialized():  # another test module's cluster: this test is about the one the command starts
        pytest.skip("a Ray cluster is already connected in this process")
    args = ["synth", "depth-dataset", "--n", "6", "--seed", "3", "--size", "80", "60", "--views-per-scene", "3",
            "--max-objects", "2", "--workers", "2", "--no-progress"]
    assert main([*args, "--out", str(tmp_path / "local")]) == 0
    assert main([*args, "--out", str(tmp_path / "ray"), "--executor", "ray"]) == 0
    assert not ray.is_initialized()  # the cluster the command started is stopped
    local, remote = _files(tmp_path / "local"), _files(tmp_path / "ray")
    assert len([k for k in local if k.startswith("rgb/")]) == 6 and local == remote


@pytest.mark.parametrize("command", [
    ["synth", "sequences", "--n", "1"],
    ["synth", "depth-dataset", "--n", "1"],
    ["sim", "trials", "--method", "b-ssc", "--subjects", "1", "--trials-per-object", "1"],
])
def test_ray_address_without_the_ray_executor_exits_2(tmp_path, capsys, command):
    assert main([*command, "--out", str(tmp_path / "o"), "--ray-address", "127.0.0.1:6379"]) == 2
    assert "only with the ray executor" in capsys.readouterr().err
    assert not (tmp_path / "o").exists()


def test_eval_pipeline_resumes_runs_of_the_same_config(analytic_seq, tmp_path, monkeypatch):
    import byogg.cli.eval_units as units

    root, _, _ = analytic_seq
    out = tmp_path / "ev"
    assert main(["eval", "pipeline", str(root), "--out", str(out)]) == 0
    report = (out / "report.json").read_text()

    def no_run(*a, **k):
        raise AssertionError("a run of the same configuration was made again")

    monkeypatch.setattr(units, "run_to_dir", no_run)
    assert main(["eval", "pipeline", str(root), "--out", str(out)]) == 0  # evaluated from the run folder
    assert (out / "report.json").read_text() == report
    with pytest.raises(AssertionError, match="made again"):  # another configuration runs again
        main(["eval", "pipeline", str(root), "--out", str(out), "--set", "pipeline.seed=5"])
