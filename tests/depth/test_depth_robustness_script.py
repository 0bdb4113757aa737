"""scripts/depth_robustness.py: each perturbation keeps the image's size and type; the script runs on a small dataset."""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

import numpy as np
import pytest

from byogg.geometry.camera import HANNES_640x480
from byogg.io.calibration import write_intrinsics
from byogg.io.images import write_depth_png, write_rgb

SCRIPT = Path(__file__).resolve().parents[2] / "scripts" / "depth_robustness.py"


@pytest.fixture(scope="module")
def script():
    spec = importlib.util.spec_from_file_location("depth_robustness", SCRIPT)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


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
    assert [r[:18].strip() for r in rows] == list(script.PERTURBATIONS)
    for r in rows:
        d1, absrel = (float(x) for x in r[18:].split())
        assert 0.0 <= d1 <= 1.0 and absrel >= 0.0
