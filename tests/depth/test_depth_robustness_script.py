"""scripts/depth_robustness.py: each perturbation keeps the image's size and type; the script runs on a small dataset."""

from __future__ import annotations

import sys

import numpy as np
import pytest

from byogg.geometry.camera import HANNES_640x480
from byogg.io.calibration import write_intrinsics
from byogg.io.images import write_depth_png, write_rgb


@pytest.fixture(scope="module")
def script(load_script):
    return load_script("depth_robustness")


def test_perturbations_keep_size_and_type_and_change_the_image(script):
    rng = np.random.default_rng(0)
    im = rng.integers(0, 255, (48, 64, 3), dtype=np.uint8)
    for name, f in script.PERTURBATIONS.items():
        out = f(im)
        assert out.shape == im.shape and out.dtype == np.uint8, name
        assert np.array_equal(out, im) == (name == "none"), name


def test_script_prints_one_row_per_perturbation(script, tmp_path, monkeypatch, capsys):
    K = HANNES_640x480.scaled(128, 96)
    (tmp_path / "rgb").mkdir()
    (tmp_path / "depth").mkdir()
    rng = np.random.default_rng(1)
    for i in range(2):
        write_rgb(tmp_path / "rgb" / f"f{i}.png", rng.integers(0, 255, (96, 128, 3), dtype=np.uint8))
        write_depth_png(tmp_path / "depth" / f"f{i}.png", np.full((96, 128), 0.6))
    write_intrinsics(tmp_path / "intrinsics.txt", K)
    monkeypatch.setattr(sys, "argv", ["depth_robustness.py", str(tmp_path), "--limit", "2"])
    script.main()
    lines = capsys.readouterr().out.strip().splitlines()
    assert lines[0].startswith("tiny on 2 images")
    rows = lines[2:]
    fov = [f"field of view 1/{z:g}" for z in script.ZOOMS]
    assert [r[:20].strip() for r in rows] == list(script.PERTURBATIONS) + fov
    for r in rows:
        d1, absrel, bias = (float(x) for x in r[20:].split())
        assert 0.0 <= d1 <= 1.0 and absrel >= 0.0 and abs(bias) < 5.0


def test_centre_crop_keeps_the_focal_length_and_the_pixels(script):
    K = HANNES_640x480.scaled(128, 96)
    img = np.zeros((96, 128, 3), dtype=np.uint8)
    gt = np.arange(96 * 128, dtype=np.float32).reshape(96, 128)
    im2, gt2, K2 = script.centre_crop(img, gt, K, 2.0)
    assert gt2.shape == (48, 64) and im2.shape == (48, 64, 3) and K2.size_wh == (64, 48)
    assert (K2.fx, K2.fy) == (K.fx, K.fy)
    # the crop starts at (32, 24): the principal point and the pixels move with it
    assert gt2[30, 40] == gt[30 + 24, 40 + 32] and K2.cx == K.cx - 32 and K2.cy == K.cy - 24
