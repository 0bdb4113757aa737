"""The ``constant`` depth baseline: one depth everywhere, through the registry and ``byogg eval depth``."""

import json

import numpy as np
import pytest
from click.testing import CliRunner

from byogg.cli.main import cli
from byogg.depth import DEPTH, DepthEstimator
from byogg.depth.constant import TRAINING_MEDIAN_DEPTH_M, ConstantDepth, ConstantDepthConfig
from byogg.errors import ConfigError
from byogg.geometry.camera import Intrinsics
from byogg.io.calibration import write_intrinsics
from byogg.io.images import write_depth_png, write_rgb
from byogg.types import RgbFrame

K = Intrinsics(fx=50.0, fy=50.0, cx=31.5, cy=23.5, width_px=64, height_px=48)


def _frame():
    return RgbFrame(image_rgb_u8=np.zeros((48, 64, 3), np.uint8), intrinsics=K, timestamp_s=0.0)


def test_smoke_and_feature():
    est = DEPTH.create("constant")
    assert isinstance(est, DepthEstimator) and isinstance(est, ConstantDepth)
    d = est.predict(_frame())
    assert d.depth_m.shape == (48, 64) and d.valid_fraction == 1.0
    np.testing.assert_allclose(d.depth_m, TRAINING_MEDIAN_DEPTH_M, rtol=1e-6)
    np.testing.assert_allclose(DEPTH.create("constant", depth_m=1.3).predict(_frame()).depth_m, 1.3, rtol=1e-6)


def test_exception():
    with pytest.raises(ConfigError, match="depth_m"):
        ConstantDepthConfig(depth_m=0.0)


def test_eval_depth_cli_reports_the_baseline_and_its_scale_ratio(tmp_path):
    data = tmp_path / "data"
    (data / "rgb").mkdir(parents=True)
    (data / "depth").mkdir()
    write_intrinsics(data / "intrinsics.txt", K)
    for i, z in enumerate((0.646 * 2.0, 0.646 * 1.5, 0.646)):  # gt / pred = 2, 1.5, 1 -> median 1.5
        write_rgb(data / "rgb" / f"{i:06d}.png", np.full((48, 64, 3), 90, np.uint8))
        write_depth_png(data / "depth" / f"{i:06d}.png", np.full((48, 64), z, np.float32))
    r = CliRunner().invoke(cli, ["eval", "depth", "--model", "constant", "--data", str(data), "--out",
                                  str(tmp_path / "ev")])
    assert r.exit_code == 0, r.output
    m = json.loads((tmp_path / "ev" / "metrics.json").read_text())["metrics"]
    assert m["scale_ratio"] == pytest.approx(1.5, rel=2e-3)  # depth PNGs hold whole millimetres
    assert m["delta1"] == pytest.approx(1 / 3)
    assert "gt/pred" in r.output and "1.50" in r.output
