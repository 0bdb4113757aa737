"""``byogg synth`` CLI (click), for a tiny n."""

from __future__ import annotations

import json

import pytest
from click.testing import CliRunner

from byogg.cli.synth import synth

pytest.importorskip("mujoco")


def test_synth_sequences_cli(tmp_path):
    r = CliRunner().invoke(synth, ["sequences", "--n", "1", "--seed", "4", "--out", str(tmp_path / "s"),
                                   "--objects", "baseball,mug", "--camera", "d435", "--size", "160", "120",
                                   "--max-objects", "3", "--workers", "1", "--no-progress"])
    assert r.exit_code == 0, r.output + repr(r.exception)
    seq = tmp_path / "s" / "seq_000000"
    meta = json.loads((seq / "meta.json").read_text())
    assert meta["target"] in ("baseball", "mug") and meta["camera"] == "d435"
    assert 45 <= meta["n_frames"] <= 90
    fx = float((seq / "intrinsics.txt").read_text().split()[0])
    assert fx == pytest.approx(614.1330 / 4, rel=1e-4)
    # second call: resumes (nothing to do) and says so
    r2 = CliRunner().invoke(synth, ["sequences", "--n", "1", "--seed", "4", "--out", str(tmp_path / "s"),
                                    "--size", "160", "120", "--workers", "1", "--no-progress"])
    assert r2.exit_code == 0 and "1 sequences" in r2.output


def test_synth_depth_dataset_cli(tmp_path, tmp_path_factory):
    K = tmp_path / "K.txt"
    K.write_text("300 300 80 60\n160 120\n")
    r = CliRunner().invoke(synth, ["depth-dataset", "--n", "2", "--seed", "0", "--out", str(tmp_path / "d"),
                                   "--split-objects", "known", "--camera", str(K), "--views-per-scene", "2",
                                   "--workers", "1", "--no-progress"])
    assert r.exit_code == 0, r.output + repr(r.exception)
    assert len(list((tmp_path / "d" / "rgb").glob("*.png"))) == 2
    assert (tmp_path / "d" / "intrinsics.txt").read_text().split()[:2] == ["300.000000", "300.000000"]


def test_synth_bad_camera(tmp_path):
    r = CliRunner().invoke(synth, ["sequences", "--n", "1", "--out", str(tmp_path), "--camera", "gopro"])
    assert r.exit_code != 0
