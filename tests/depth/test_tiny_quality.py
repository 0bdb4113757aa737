"""A quality guard for the shipped ``tiny`` depth weights, on a small rendered set.

Eight views of tabletops with the unseen (test) objects, as the palm camera sees them at the start of a
reach (``handcam`` views, the Hannes camera at 320x240), are rendered with :mod:`byogg.sim.depth_dataset`
(MuJoCo). Measured on this set (delta1 up, AbsRel down):

==========================================  ======  ======
predictor                                   delta1  AbsRel
==========================================  ======  ======
the shipped weights                         0.888   0.101
its output x 1.15 (a 15 % scale error)      0.877   0.161
its output x 0.87                           0.734   0.164
its conv kernels + noise of 10 % of std     0.869   0.154
its conv kernels + noise of 20 % of std     0.788   0.190
its output x 1.3                            0.475   0.264
the best constant depth                     0.420   0.443
==========================================  ======  ======

The thresholds (delta1 >= 0.85 and AbsRel <= 0.13) sit between the shipped weights and every perturbed
predictor: a retrain that loses its metric scale by 13 % or more, or whose weights are as far off as
10 % noise, fails.
"""

from __future__ import annotations

import numpy as np
import pytest

from byogg.depth.tiny import DEFAULT_WEIGHTS, TinyDepth, TinyDepthConfig
from byogg.eval.depth import aggregate_metrics, depth_metrics
from byogg.types import RgbFrame

pytest.importorskip("mujoco")

from byogg.sim.depth_dataset import VIEW_PRESETS, DepthDatasetConfig, render_scene_views  # noqa: E402

MIN_DELTA1 = 0.85
MAX_ABS_REL = 0.13
SEED, N_SCENES, N_VIEWS = 0, 4, 2


@pytest.fixture(scope="module")
def views():
    """(rgb, ground-truth depth) of the 8 views, and their intrinsics."""
    cfg = DepthDatasetConfig(split="unknown", width_px=320, height_px=240, views_per_scene=N_VIEWS,
                             **VIEW_PRESETS["handcam"])
    out = [(rgb, d) for s in range(N_SCENES) for v, rgb, d, _ in render_scene_views(cfg, SEED, s, N_VIEWS) if v >= 0]
    return out, cfg.intrinsics()


def _predict(est, views):
    data, K = views
    return [est.predict(RgbFrame(image_rgb_u8=rgb, intrinsics=K, timestamp_s=0.0)).depth_m for rgb, _ in data]


def _metrics(preds, views):
    m = aggregate_metrics(depth_metrics(p, g) for p, (_, g) in zip(preds, views[0], strict=True))
    assert m["n_images"] == N_SCENES * N_VIEWS
    return m


def _passes(m) -> bool:
    return m["delta1"] >= MIN_DELTA1 and m["abs_rel"] <= MAX_ABS_REL


@pytest.fixture(scope="module")
def shipped(views):
    return _predict(TinyDepth(), views)


def test_the_shipped_weights_pass(shipped, views):
    m = _metrics(shipped, views)
    assert _passes(m), f"tiny on the rendered set: delta1 {m['delta1']:.3f} (>= {MIN_DELTA1}), " \
                       f"AbsRel {m['abs_rel']:.3f} (<= {MAX_ABS_REL})"


@pytest.mark.parametrize("scale", [0.87, 1.15, 1.3])
def test_a_scale_error_fails(shipped, views, scale):
    assert not _passes(_metrics([p * np.float32(scale) for p in shipped], views))


def test_a_constant_depth_fails(views):
    gts = [g for _, g in views[0]]
    band = np.concatenate([g[(g > 0.2) & (g < 2.0)] for g in gts])
    const = np.float32(np.exp(np.median(np.log(band))))  # the best single depth for log errors
    assert not _passes(_metrics([np.full_like(g, const) for g in gts], views))


def test_noisy_weights_fail(views, tmp_path):
    onnx = pytest.importorskip("onnx")
    from onnx import numpy_helper

    model = onnx.load(str(DEFAULT_WEIGHTS))
    rng = np.random.default_rng(0)
    for init in model.graph.initializer:
        a = numpy_helper.to_array(init)
        if a.dtype == np.float32 and a.ndim == 4:  # convolution kernels
            noisy = a + rng.normal(0.0, 0.1 * a.std(), a.shape).astype(np.float32)
            init.CopyFrom(numpy_helper.from_array(noisy, init.name))
    path = tmp_path / "noisy.onnx"
    onnx.save(model, str(path))
    assert not _passes(_metrics(_predict(TinyDepth(TinyDepthConfig(weights=str(path))), views), views))
