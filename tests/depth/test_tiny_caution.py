"""The `tiny` component's out-of-distribution caution: the flip disagreement and its one-line warning."""

import logging

import numpy as np

from byogg.depth.tiny import TinyDepth, TinyDepthConfig, network_input, resize_rgb
from byogg.geometry.camera import HANNES_640x480
from byogg.types import RgbFrame

K = HANNES_640x480.scaled(320, 240)


def _frame(seed=0, index=0):
    img = np.random.default_rng(seed).integers(0, 255, (K.height_px, K.width_px, 3), dtype=np.uint8)
    return RgbFrame(image_rgb_u8=img, intrinsics=K, timestamp_s=0.0, index=index)


def test_flip_disagreement_is_the_median_log_ratio_of_the_two_passes():
    est = TinyDepth(TinyDepthConfig(caution_flip_disagreement=5.0))
    f = _frame()
    est.predict(f)
    size = est.input_size_wh
    img = resize_rgb(f.image_rgb_u8, size)
    x, k = network_input(img, K.scaled(*size))
    xm, km = network_input(np.ascontiguousarray(img[:, ::-1]), K.scaled(*size))
    km[0, 2] = (size[0] - 1) - km[0, 2]
    (a,) = est.session.run(None, {"image": x, "intrinsics": k})
    (b,) = est.session.run(None, {"image": xm, "intrinsics": km})
    want = np.median(np.abs(np.log(a[0, 0] / b[0, 0, :, ::-1]))[::2, ::2])
    assert want > 0
    np.testing.assert_allclose(est.last_flip_disagreement, want, rtol=1e-3)


def test_warns_once_above_the_threshold_and_never_when_off(caplog):
    with caplog.at_level(logging.WARNING, logger="byogg.depth.tiny"):
        on = TinyDepth(TinyDepthConfig(caution_flip_disagreement=1e-9))
        on.predict(_frame(0, 7))
        on.predict(_frame(1, 8))
        off = TinyDepth(TinyDepthConfig(caution_flip_disagreement=0.0))
        off.predict(_frame(0, 9))
        assert off.last_flip_disagreement is None
        high = TinyDepth(TinyDepthConfig(caution_flip_disagreement=50.0))
        high.predict(_frame(0, 10))
    lines = [r.getMessage() for r in caplog.records if r.name == "byogg.depth.tiny"]
    assert len(lines) == 1 and "frame 7 looks unlike" in lines[0] and "--depth sensor" in lines[0]
