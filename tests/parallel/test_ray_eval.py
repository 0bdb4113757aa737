"""``byogg eval pipeline|depth|odometry --executor ray`` on a loopback cluster (conftest.py): the local results."""

from __future__ import annotations

import json
import shutil

import numpy as np
import pytest

from byogg.cli.main import main
from byogg.geometry.camera import Intrinsics
from byogg.io.calibration import write_intrinsics
from byogg.io.images import write_depth_png, write_rgb


def _without_times(d):
    """``d`` without the keys that measure the machine (``*_ms*``, ``*_s`` durations, ``wall``)."""
    if isinstance(d, dict):
        return {k: _without_times(v) for k, v in d.items() if "_ms" not in k and "wall" not in k}
    if isinstance(d, list):
        return [_without_times(v) for v in d]
    return d


@pytest.fixture(scope="module")
def two_sequences(analytic_seq, tmp_path_factory):
    root, _, _ = analytic_seq
    folder = tmp_path_factory.mktemp("two")
    shutil.copytree(root, folder / "a")
    shutil.copytree(root, folder / "b")
    return folder


def test_eval_pipeline_on_ray(cluster, two_sequences, tmp_path):
    common = ["eval", "pipeline", str(two_sequences), "--set", "pipeline.seed=2"]
    assert main([*common, "--out", str(tmp_path / "local")]) == 0
    assert main([*common, "--out", str(tmp_path / "ray"), "--executor", "ray", "--ray-data", "driver"]) == 0
    local = json.loads((tmp_path / "local" / "report.json").read_text())
    remote = json.loads((tmp_path / "ray" / "report.json").read_text())
    for r in local["runs"] + remote["runs"]:
        r.pop("sequence")
    assert local["n_sequences"] == 2 and local == remote
    for name in ("a", "b"):
        assert (tmp_path / "ray" / name / "trajectory.txt").read_bytes() == \
            (tmp_path / "local" / name / "trajectory.txt").read_bytes()


def test_eval_odometry_on_ray(cluster, two_sequences, tmp_path):
    common = ["eval", "odometry", str(two_sequences), "--odometry", "anchored", "--depth", "sensor"]
    assert main([*common, "--out", str(tmp_path / "local")]) == 0
    assert main([*common, "--out", str(tmp_path / "ray"), "--executor", "ray"]) == 0
    local = json.loads((tmp_path / "local" / "results.json").read_text())
    remote = json.loads((tmp_path / "ray" / "results.json").read_text())
    assert len(local["sequences"]) == 2 and _without_times(local) == _without_times(remote)
    for name in ("a", "b"):
        assert (tmp_path / "ray" / name / "estimate.tum").read_bytes() == \
            (tmp_path / "local" / name / "estimate.tum").read_bytes()


def test_eval_depth_on_ray(cluster, tmp_path):
    data = tmp_path / "data"
    (data / "rgb").mkdir(parents=True)
    (data / "depth").mkdir()
    rng = np.random.default_rng(0)
    for i in range(20):  # two units of 16 and 4 images
        write_rgb(data / "rgb" / f"{i:06d}.png", rng.integers(0, 255, (48, 64, 3), dtype=np.uint8))
        write_depth_png(data / "depth" / f"{i:06d}.png", np.full((48, 64), 0.4 + 0.05 * i))
    write_intrinsics(data / "intrinsics.txt", Intrinsics(fx=60.0, fy=60.0, cx=32.0, cy=24.0, width_px=64, height_px=48))
    common = ["eval", "depth", "--model", "tiny", "--data", str(data)]
    assert main([*common, "--out", str(tmp_path / "local")]) == 0
    assert main([*common, "--out", str(tmp_path / "ray"), "--executor", "ray", "--gpus-per-task", "0"]) == 0
    csv_local = (tmp_path / "local" / "per_image.csv").read_text()
    assert csv_local == (tmp_path / "ray" / "per_image.csv").read_text() and len(csv_local.splitlines()) == 21
    local = json.loads((tmp_path / "local" / "metrics.json").read_text())
    remote = json.loads((tmp_path / "ray" / "metrics.json").read_text())
    assert _without_times(local) == _without_times(remote)
