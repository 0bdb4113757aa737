"""scripts/depth_downsize.py: training on the downsized folder loads the same arrays and cameras as on the original."""

from __future__ import annotations

import numpy as np
import pytest

from byogg.geometry.camera import HANNES_640x480
from byogg.io.calibration import write_intrinsics
from byogg.io.images import write_depth_png, write_rgb
from byogg.training.data import DepthFolder


@pytest.fixture(scope="module")
def script(load_script):
    return load_script("depth_downsize")


def test_downsized_folder_loads_as_the_original(script, tmp_path):
    src = tmp_path / "src"
    (src / "rgb").mkdir(parents=True)
    (src / "depth").mkdir()
    write_intrinsics(src / "intrinsics.txt", HANNES_640x480.scaled(128, 96))
    rng = np.random.default_rng(0)
    for i in range(3):
        write_rgb(src / "rgb" / f"{i:06d}.png", rng.integers(0, 255, (96, 128, 3), dtype=np.uint8))
        gt = rng.uniform(0.2, 2.5, (96, 128)).astype(np.float32)
        gt[:5] = 0.0
        write_depth_png(src / "depth" / f"{i:06d}.png", gt)
    assert script.downsize(src, tmp_path / "small", (40, 30)) == 3
    assert script.downsize(src, tmp_path / "small", (40, 30)) == 0  # resumes: nothing left to do
    a, b = DepthFolder(src, (40, 30)), DepthFolder(tmp_path / "small", (40, 30))
    np.testing.assert_array_equal(a.rgb_u8, b.rgb_u8)
    np.testing.assert_array_equal(a.depth_mm, b.depth_mm)
    ka, kb = a.cameras[0], b.cameras[0]
    np.testing.assert_allclose([kb.fx, kb.fy, kb.cx, kb.cy], [ka.fx, ka.fy, ka.cx, ka.cy], atol=1e-5)
