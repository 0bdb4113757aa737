"""``anchored`` corners above their cell's noise (``feature_noise_factor``, off by default): a plain surface
under sensor noise gives isotropic corner responses everywhere, which the test keeps from becoming tracks."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from byogg.errors import ConfigError
from byogg.odometry import AnchoredConfig
from byogg.odometry.anchored.tracking import detect_corners


def _plain_table_with_a_small_object() -> np.ndarray:
    """A grey table with sensor noise (sd 2 grey levels) and a 60x60 px textured object in the middle."""
    rng = np.random.default_rng(0)
    img = 110 + 2.0 * rng.standard_normal((240, 320))
    tex = cv2.resize(rng.integers(0, 256, (12, 12)).astype(np.float64), (60, 60), interpolation=cv2.INTER_NEAREST)
    img[90:150, 130:190] = cv2.GaussianBlur(tex, (0, 0), 1.0)
    return np.clip(img, 0, 255).astype(np.uint8)


def test_corners_only_on_the_object_not_on_the_noise():
    """With the test, every corner is on the object; without it, most are on the noise."""
    gray = _plain_table_with_a_small_object()
    mask = np.full(gray.shape, 255, np.uint8)
    on_object = lambda p: (p[:, 0] >= 124) & (p[:, 0] <= 196) & (p[:, 1] >= 84) & (p[:, 1] <= 156)  # noqa: E731
    pts = detect_corners(gray, mask, 300, AnchoredConfig(min_feature_distance_px=6.0, feature_noise_factor=3.0))
    assert len(pts) >= 10 and on_object(pts).all()
    noisy = detect_corners(gray, mask, 300, AnchoredConfig(min_feature_distance_px=6.0))  # default: no test
    assert (~on_object(noisy)).sum() > 100  # without the test the noise gives most of the corners


def test_exception_noise_factor():
    with pytest.raises(ConfigError, match="feature_noise_factor"):
        AnchoredConfig(feature_noise_factor=-1.0)
