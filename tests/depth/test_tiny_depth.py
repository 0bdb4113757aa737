"""The `tiny` component: shipped weights, no torch needed, errors, registry."""

import subprocess
import sys
import textwrap

import numpy as np
import pytest

from byogg.depth import DEPTH, DepthEstimator
from byogg.depth.tiny import DEFAULT_WEIGHTS, TinyDepth, TinyDepthConfig
from byogg.errors import ConfigError, InputError, WeightsError
from byogg.geometry.camera import HANNES_640x480, Intrinsics
from byogg.types import DepthMap, RgbFrame

K_SMALL = HANNES_640x480.scaled(160, 120)


def _frame(K=K_SMALL, seed=0):
    img = np.random.default_rng(seed).integers(0, 255, (K.height_px, K.width_px, 3), dtype=np.uint8)
    return RgbFrame(image_rgb_u8=img, intrinsics=K, timestamp_s=0.0)


def test_shipped_weights_small_and_present():
    assert DEFAULT_WEIGHTS.is_file()
    assert DEFAULT_WEIGHTS.stat().st_size <= 20e6
    assert DEFAULT_WEIGHTS.with_suffix(".json").is_file()


def test_smoke_registry():
    est = DEPTH.create("tiny")
    assert isinstance(est, DepthEstimator)
    d = est.predict(_frame())
    assert isinstance(d, DepthMap)
    assert d.depth_m.shape == (120, 160) and d.valid_mask.shape == (120, 160)
    assert np.all(np.isfinite(d.depth_m))
    assert np.all(d.depth_m[d.valid_mask] > 0.05) and np.all(d.depth_m[d.valid_mask] <= 3.0)
    assert np.all(d.depth_m[~d.valid_mask] == 0)


def test_predicts_without_torch():
    """The core install path: torch import is blocked in a subprocess."""
    code = textwrap.dedent("""
        import sys
        sys.modules['torch'] = None
        import numpy as np
        from byogg.depth import DEPTH
        from byogg.geometry.camera import HANNES_640x480
        from byogg.types import RgbFrame
        K = HANNES_640x480.scaled(96, 72)
        img = np.full((72, 96, 3), 128, np.uint8)
        d = DEPTH.create('tiny').predict(RgbFrame(image_rgb_u8=img, intrinsics=K, timestamp_s=0.0))
        assert d.depth_m.shape == (72, 96)
        assert 'torch' not in sys.modules or sys.modules['torch'] is None
        print('ok', float(d.depth_m.max()) > 0)
    """)
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert r.returncode == 0, r.stderr
    assert r.stdout.strip() == "ok True"


def test_missing_weights(tmp_path):
    missing = tmp_path / "nope.onnx"
    with pytest.raises(WeightsError, match="nope.onnx.*not found"):
        TinyDepth(TinyDepthConfig(weights=str(missing)))


def test_not_an_onnx_file(tmp_path):
    bad = tmp_path / "bad.onnx"
    bad.write_bytes(b"not a model")
    with pytest.raises(WeightsError, match="bad.onnx.*not a readable ONNX"):
        TinyDepth(TinyDepthConfig(weights=str(bad)))


def test_wrong_onnx_io(tmp_path):
    onnx = pytest.importorskip("onnx")
    from onnx import TensorProto, helper

    x = helper.make_tensor_value_info("input", TensorProto.FLOAT, ["n", 3, "h", "w"])
    y = helper.make_tensor_value_info("output", TensorProto.FLOAT, ["n", 3, "h", "w"])
    g = helper.make_graph([helper.make_node("Relu", ["input"], ["output"])], "g", [x], [y])
    m = helper.make_model(g, opset_imports=[helper.make_opsetid("", 17)])
    m.ir_version = 8
    path = tmp_path / "other.onnx"
    onnx.save(m, str(path))
    with pytest.raises(WeightsError, match="other.onnx: not a 'tiny' depth model"):
        TinyDepth(TinyDepthConfig(weights=str(path)))


def test_bad_images():
    est = TinyDepth()
    K = K_SMALL
    with pytest.raises(InputError, match="uint8"):
        est.predict_array(np.zeros((120, 160, 3), np.float32), K)
    with pytest.raises(InputError, match=r"\(H, W, 3\)"):
        est.predict_array(np.zeros((120, 160, 4), np.uint8), K)
    with pytest.raises(InputError, match=r"\(H, W, 3\)"):
        est.predict_array(np.zeros((120, 160), np.uint8), K)
    with pytest.raises(InputError, match="160x120"):
        est.predict_array(np.zeros((100, 160, 3), np.uint8), K)
    tiny_K = Intrinsics(fx=20.0, fy=20.0, cx=8.0, cy=8.0, width_px=16, height_px=16)
    with pytest.raises(InputError, match="too small"):
        est.predict_array(np.zeros((16, 16, 3), np.uint8), tiny_K)


def test_config_exception():
    with pytest.raises(ConfigError, match="min_depth_m"):
        TinyDepthConfig(min_depth_m=2.0, max_depth_m=1.0)
    with pytest.raises(ConfigError, match="input_size_wh"):
        TinyDepthConfig(input_size_wh=(16, 240))
    with pytest.raises(ConfigError, match="unknown parameter"):
        DEPTH.create("tiny", weight="x")


def test_resize_invariance_of_metric_scale():
    """Same image at two resolutions (scaled intrinsics): the metric depth agrees (it is resized internally)."""
    est = TinyDepth()
    K = HANNES_640x480.scaled(320, 240)
    import cv2

    coarse = np.random.default_rng(2).integers(0, 255, (15, 20, 3), dtype=np.uint8)
    img = cv2.resize(coarse, (320, 240), interpolation=cv2.INTER_CUBIC)  # image content, not pixel noise
    big = cv2.resize(img, (640, 480), interpolation=cv2.INTER_LINEAR)
    a = est.predict_array(img, K)
    b = est.predict_array(big, HANNES_640x480)
    b_small = cv2.resize(b, (320, 240), interpolation=cv2.INTER_AREA)
    assert np.median(np.abs(a - b_small) / a) < 0.05


@pytest.mark.slow
def test_shipped_model_beats_a_constant_on_unseen_objects():
    """The shipped weights are trained: on rendered scenes of unknown objects they beat the best constant depth."""
    pytest.importorskip("mujoco")
    from byogg.eval.depth import aggregate_metrics, depth_metrics
    from byogg.sim.depth_dataset import DepthDatasetConfig, render_scene_views

    cfg = DepthDatasetConfig(split="unknown", width_px=320, height_px=240)
    K = cfg.intrinsics()
    est = TinyDepth()
    views = [(rgb, d) for s in (101, 102) for v, rgb, d, _ in render_scene_views(cfg, 9, s, 3) if v >= 0]
    gts = [d for _, d in views]
    band = np.concatenate([g[(g > 0.2) & (g < 2.0)] for g in gts])
    const = float(np.exp(np.median(np.log(band))))  # best single depth for log errors
    ours = aggregate_metrics(
        depth_metrics(est.predict(RgbFrame(image_rgb_u8=rgb, intrinsics=K, timestamp_s=0.0)).depth_m, g)
        for rgb, g in views
    )
    base = aggregate_metrics(depth_metrics(np.full_like(g, const), g) for g in gts)
    assert ours["n_images"] == 6
    assert ours["log10"] < base["log10"]
    assert ours["delta2"] > base["delta2"]
