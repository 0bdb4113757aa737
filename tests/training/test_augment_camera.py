"""byogg.training.data.augment: the blur and tone-curve augmentations, and that off they leave the stream alone."""

import numpy as np
import pytest

pytest.importorskip("torch")  # the training package's extra

from byogg.errors import ConfigError  # noqa: E402
from byogg.training.data import AugmentConfig, augment  # noqa: E402

NONE = dict(p_flip=0.0, brightness=0.0, contrast=0.0, saturation=0.0, channel_gain=0.0, noise_std=0.0, p_zoom=0.0)


def _sample():
    rgb = np.zeros((24, 32, 3), np.uint8)
    rgb[:, 16:] = 200
    return rgb, np.ones((24, 32), np.float32), np.array([30.0, 30.0, 15.5, 11.5], np.float32)


def test_blur_softens_an_edge_and_gamma_bends_the_tone_curve():
    rgb, d, K = _sample()
    x, _, _ = augment(rgb, d, K, AugmentConfig(**NONE, p_blur=1.0, max_blur_px=1.5), np.random.default_rng(0))
    assert 0.0 < x[5, 15, 0] < x[5, 16, 0] < 200 / 255  # the step is ramped on both sides
    g = AugmentConfig(**NONE, gamma=0.5)
    for seed in range(4):
        rng = np.random.default_rng(seed)
        rng.random()  # the p_flip draw augment makes first
        expo = np.exp(rng.uniform(-0.5, 0.5))
        y, _, _ = augment(rgb, d, K, g, np.random.default_rng(seed))
        assert y[0, 20, 0] == pytest.approx((200 / 255) ** expo, abs=1e-5)
        assert y[0, 0, 0] == 0.0


def test_off_keeps_the_random_stream():
    rgb, d, K = _sample()
    base = AugmentConfig()
    off = AugmentConfig(p_blur=0.0, gamma=0.0)
    a = augment(rgb, d, K, base, np.random.default_rng(3))[0]
    b = augment(rgb, d, K, off, np.random.default_rng(3))[0]
    np.testing.assert_array_equal(a, b)
    with pytest.raises(ConfigError, match="gamma"):
        AugmentConfig(gamma=2.0)
