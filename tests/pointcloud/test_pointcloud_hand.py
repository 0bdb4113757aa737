"""Tests of the hand exclusion of byogg.pointcloud.cloud: hand_mask and depth_to_cloud's exclude_mask."""

from __future__ import annotations

import numpy as np
import pytest

from byogg.errors import ConfigError, ShapeError
from byogg.geometry.camera import Intrinsics
from byogg.pointcloud import CloudConfig, depth_to_cloud, hand_mask
from byogg.types import DepthMap

K = Intrinsics(fx=100.0, fy=100.0, cx=49.5, cy=39.5, width_px=100, height_px=80)


def scene() -> tuple[DepthMap, np.ndarray, np.ndarray]:
    """A table at 0.5 m, a finger at 0.05 m entering from the bottom border, a near object at 0.08 m
    in the middle (not touching a border). Returns (depth, finger pixels, object pixels)."""
    d = np.full((80, 100), 0.5, np.float32)
    finger = np.zeros((80, 100), bool)
    finger[66:, 20:30] = True  # rows 66..79 reach the bottom border
    obj = np.zeros((80, 100), bool)
    obj[30:40, 45:60] = True
    d[finger] = 0.05
    d[obj] = 0.08
    return DepthMap.from_raw(d, K), finger, obj


def test_hand_mask_is_the_near_region_at_the_border():
    depth, finger, obj = scene()
    m = hand_mask(depth, 0.10)
    np.testing.assert_array_equal(m, finger)
    grown = hand_mask(depth, 0.10, margin_px=2)
    assert grown[finger].all() and not grown[obj].any()
    assert grown.sum() == (14 + 2) * (10 + 4)  # 2 px on three sides (the border clips the fourth)


def test_cloud_leaves_out_the_hand_and_keeps_the_near_object():
    depth, finger, obj = scene()
    n = int(depth.valid_mask.sum())
    plain = depth_to_cloud(depth, cfg=CloudConfig(n_points=n), rng=np.random.default_rng(0))
    cropped = depth_to_cloud(depth, cfg=CloudConfig(n_points=n, hand_max_depth_m=0.10, hand_margin_px=0),
                             rng=np.random.default_rng(0))
    on = lambda c, m: int(m[c.pixels_uv[:, 1], c.pixels_uv[:, 0]].sum())  # noqa: E731
    assert on(plain, finger) == finger.sum()  # the default crop keeps the hand
    assert on(cropped, finger) == 0
    assert on(cropped, obj) == obj.sum()
    assert len(cropped) == n - finger.sum()


def test_a_near_region_filling_the_view_is_not_the_hand():
    d = np.full((80, 100), 0.5, np.float32)
    d[:, :40] = 0.04  # 40 % of the image at 4 cm, touching three borders: an object filling the view
    depth = DepthMap.from_raw(d, K)
    assert not hand_mask(depth, 0.10, max_fraction=0.25).any()
    assert hand_mask(depth, 0.10, max_fraction=0.5).sum() == 80 * 40


def test_exclude_mask_drops_its_pixels():
    depth, finger, _ = scene()
    ex = np.zeros((80, 100), bool)
    ex[:10] = True
    c = depth_to_cloud(depth, cfg=CloudConfig(n_points=10_000), rng=np.random.default_rng(0), exclude_mask=ex)
    assert len(c) == 80 * 100 - ex.sum()
    assert (c.pixels_uv[:, 1] >= 10).all()


def test_exception_exclude_mask_shape_and_config():
    depth, _, _ = scene()
    with pytest.raises(ShapeError, match="exclude_mask"):
        depth_to_cloud(depth, rng=np.random.default_rng(0), exclude_mask=np.zeros((80, 99), bool))
    with pytest.raises(ShapeError, match="exclude_mask"):
        depth_to_cloud(depth, rng=np.random.default_rng(0), exclude_mask=np.zeros((80, 100), np.uint8))
    with pytest.raises(ConfigError, match="cloud.hand_max_depth_m"):
        CloudConfig(hand_max_depth_m=-0.1)
    with pytest.raises(ConfigError, match="cloud.hand_margin_px"):
        CloudConfig(hand_margin_px=-1)
    with pytest.raises(ConfigError, match="cloud.hand_max_fraction"):
        CloudConfig(hand_max_fraction=0.0)
