"""scripts/depth_real_data.py: the camera-effects pass over a depth data set (deterministic, depth untouched)."""

from __future__ import annotations

import numpy as np
import pytest

from byogg.geometry.camera import HANNES_640x480
from byogg.io.calibration import write_intrinsics
from byogg.io.images import read_depth_png, read_rgb, write_depth_png, write_rgb


@pytest.fixture(scope="module")
def script(load_script):
    return load_script("depth_real_data")


def test_camera_effects_change_colour_only_and_repeat_exactly(script, tmp_path):
    src = tmp_path / "clean"
    (src / "rgb").mkdir(parents=True)
    (src / "depth").mkdir()
    write_intrinsics(src / "intrinsics.txt", HANNES_640x480.scaled(64, 48))
    rng = np.random.default_rng(0)
    for i in range(3):
        write_rgb(src / "rgb" / f"{i:06d}.png", rng.integers(40, 200, (48, 64, 3), dtype=np.uint8))
        write_depth_png(src / "depth" / f"{i:06d}.png", rng.uniform(0.3, 1.2, (48, 64)))
    assert script.apply_camera_effects(src, tmp_path / "a", "default", 5) == 3
    assert script.apply_camera_effects(src, tmp_path / "a", "default", 5) == 0  # resumes
    assert script.apply_camera_effects(src, tmp_path / "b", "default", 5) == 3
    for i in range(3):
        name = f"{i:06d}.png"
        a, b = read_rgb(tmp_path / "a" / "rgb" / name), read_rgb(tmp_path / "b" / "rgb" / name)
        np.testing.assert_array_equal(a, b)
        clean = read_rgb(src / "rgb" / name)
        assert a.shape == clean.shape and np.abs(a.astype(int) - clean).mean() > 1.0  # the camera changed it
        np.testing.assert_array_equal(read_depth_png(tmp_path / "a" / "depth" / name),
                                      read_depth_png(src / "depth" / name))
