"""scripts/depth_scale_gap.py: with a prediction 1.3x too far everywhere, delta1 is 0 as predicted and 1 once each
image's median scale is corrected, and the scale error (log 1.3, predicted too far) lands in its depth bins."""

from __future__ import annotations

import math
import sys

import numpy as np
import pytest

from byogg.geometry.camera import HANNES_640x480
from byogg.io.calibration import write_intrinsics
from byogg.io.images import write_depth_png, write_rgb


@pytest.fixture(scope="module")
def script(load_script):
    return load_script("depth_scale_gap")


@pytest.fixture()
def folder(tmp_path):
    K = HANNES_640x480.scaled(128, 96)
    (tmp_path / "rgb").mkdir()
    (tmp_path / "depth").mkdir()
    rng = np.random.default_rng(0)
    for i, d in enumerate((0.3, 0.5, 0.7, 1.2)):  # one image per depth bin
        write_rgb(tmp_path / "rgb" / f"f{i}.png", rng.integers(0, 255, (96, 128, 3), dtype=np.uint8))
        gt = np.full((96, 128), d)
        gt[:10] = 0.0  # no value: outside every metric
        write_depth_png(tmp_path / "depth" / f"f{i}.png", gt)
    write_intrinsics(tmp_path / "intrinsics.txt", K)
    return tmp_path


def test_scale_gap_of_a_uniformly_too_far_prediction(script, folder, monkeypatch):
    from byogg.depth.tiny import TinyDepth
    from byogg.io.sequence import open_depth_dataset

    seq = open_depth_dataset(folder)
    gts = [seq.read(i)[1] for i in range(len(seq))]
    calls = iter(gts)
    monkeypatch.setattr(
        TinyDepth, "predict_array", lambda self, rgb, K: (1.3 * next(calls)).astype(np.float32)
    )
    r = script.scale_gap(None, str(folder), limit=10, band_m=(0.2, 2.0))
    assert r["n_images"] == 4
    assert r["delta1"] == 0.0 and r["delta1_median_scaled"] == pytest.approx(1.0)
    assert r["median_abs_log_scale"] == pytest.approx(math.log(1.3), abs=2e-3)
    assert list(r["by_median_depth"]) == ["0.0-0.4 m", "0.4-0.6 m", "0.6-0.8 m", "0.8-3.0 m"]
    for n, err, bias in r["by_median_depth"].values():
        assert n == 1 and err == pytest.approx(math.log(1.3), abs=2e-3) and bias == pytest.approx(-err)


def test_script_prints_the_summary_and_the_bins(script, folder, monkeypatch, capsys):
    from byogg.depth.tiny import DEFAULT_WEIGHTS

    # the shipped network on two images of 0.3 and 0.5 m: one line per bin that holds an image
    monkeypatch.setattr(
        sys, "argv", ["depth_scale_gap.py", str(DEFAULT_WEIGHTS), str(folder), "--limit", "2"]
    )
    script.main()
    lines = capsys.readouterr().out.strip().splitlines()
    assert lines[0].startswith(f"{folder}: 2 images, delta1 ")
    assert len(lines) == 1 + 2 and all(ln.startswith("  median true depth ") for ln in lines[1:])
