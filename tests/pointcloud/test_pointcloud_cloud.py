"""Tests of byogg.pointcloud.cloud: unprojection, workspace crop, softmax(1/d) sampling."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.optimize import brentq

from byogg.errors import ConfigError, ShapeError
from byogg.geometry.camera import HANNES_640x480, Intrinsics
from byogg.pointcloud import CloudConfig, depth_to_cloud, sample_pixels
from byogg.types import DepthMap, PointCloud

K_SMALL = Intrinsics(fx=100.0, fy=100.0, cx=49.5, cy=49.5, width_px=100, height_px=100)


def two_population_depth(d_near: float, d_far: float) -> DepthMap:
    """Left half of a 100x100 image at ``d_near``, right half at ``d_far`` (all inside the crop)."""
    d = np.full((100, 100), d_far, dtype=np.float32)
    d[:, :50] = d_near
    return DepthMap.from_raw(d, K_SMALL)


def wallenius_mean_near(n_near: int, n_far: int, w_near: float, w_far: float, n: int) -> float:
    """Expected number of 'near' items when drawing n without replacement, each draw with
    probability proportional to the weights of the remaining items (Wallenius' noncentral
    hypergeometric distribution; mean by Manly's equation (1 - x/N1)^(1/w1) = (1 - y/N2)^(1/w2))."""

    def f(x: float) -> float:
        y = n - x
        return math.log1p(-x / n_near) / w_near - math.log1p(-y / n_far) / w_far

    lo, hi = max(0.0, n - n_far) + 1e-9, min(n, n_near) - 1e-9
    return brentq(f, lo, hi)


def test_smoke_shapes_and_types():
    depth = DepthMap.from_raw(np.full((480, 640), 0.6, np.float32), HANNES_640x480)
    img = np.random.default_rng(0).integers(0, 255, (480, 640, 3), dtype=np.uint8)
    cloud = depth_to_cloud(depth, img, cfg=CloudConfig(), rng=np.random.default_rng(0))
    assert isinstance(cloud, PointCloud)
    assert cloud.points_cam_m.shape == (20_000, 3) and cloud.points_cam_m.dtype == np.float32
    assert cloud.pixels_uv.shape == (20_000, 2) and cloud.pixels_uv.dtype == np.int32
    assert cloud.colors_u8.shape == (20_000, 3) and cloud.colors_u8.dtype == np.uint8


def test_points_are_the_unprojected_pixels_and_colours_match():
    rng = np.random.default_rng(1)
    d = rng.uniform(0.3, 1.5, (480, 640)).astype(np.float32)
    depth = DepthMap.from_raw(d, HANNES_640x480)
    img = rng.integers(0, 255, (480, 640, 3), dtype=np.uint8)
    cloud = depth_to_cloud(depth, img, cfg=CloudConfig(n_points=5000), rng=np.random.default_rng(2))
    u, v = cloud.pixels_uv[:, 0], cloud.pixels_uv[:, 1]
    expected = HANNES_640x480.unproject(cloud.pixels_uv.astype(np.float64), d[v, u].astype(np.float64))
    np.testing.assert_allclose(cloud.points_cam_m, expected, rtol=0, atol=1e-6)
    np.testing.assert_array_equal(cloud.colors_u8, img[v, u])


def test_feature_constant_depth_hand_computed():
    # 2x2 image, K = (fx=fy=1, cx=cy=0.5): pixel (0, 0) at z=1 -> (-0.5, -0.5, 1)
    K = Intrinsics(fx=1.0, fy=1.0, cx=0.5, cy=0.5, width_px=2, height_px=2)
    depth = DepthMap.from_raw(np.full((2, 2), 1.0, np.float32), K)
    cfg = CloudConfig(n_points=10, x_abs_max_m=1.0, y_abs_max_m=1.0)
    cloud = depth_to_cloud(depth, cfg=cfg, rng=np.random.default_rng(0))
    np.testing.assert_allclose(
        cloud.points_cam_m,
        [[-0.5, -0.5, 1.0], [0.5, -0.5, 1.0], [-0.5, 0.5, 1.0], [0.5, 0.5, 1.0]],
        atol=1e-7,
    )
    np.testing.assert_array_equal(cloud.pixels_uv, [[0, 0], [1, 0], [0, 1], [1, 1]])


def test_crop_boundaries_are_strict():
    # one row of pixels; K chosen so that x = (u - cx) * z / fx is easy to set exactly
    K = Intrinsics(fx=1.0, fy=1.0, cx=0.0, cy=0.0, width_px=8, height_px=1)
    # u = 0..7 -> x = u * z; with z = 0.25: x = 0, .25, .5 (excluded), ...; z = 2.0 excluded
    d = np.array([[0.25, 0.25, 0.25, 1.9999, 2.0, 2.5, 0.0, 0.1]], dtype=np.float32)
    depth = DepthMap.from_raw(d, K)
    cfg = CloudConfig(n_points=100, x_abs_max_m=0.5, y_abs_max_m=0.5)
    cloud = depth_to_cloud(depth, cfg=cfg, rng=np.random.default_rng(0))
    kept_u = sorted(cloud.pixels_uv[:, 0].tolist())
    # u=0: x=0 ok; u=1: x=.25 ok; u=2: x=.5 not < .5; u=3: x=6 too far sideways; u=4: z=2 not < 2;
    # u=5: z=2.5; u=6: no depth; u=7: x=.7
    assert kept_u == [0, 1]
    # |y| bound: a column of pixels
    Kc = Intrinsics(fx=1.0, fy=1.0, cx=0.0, cy=0.0, width_px=1, height_px=4)
    dc = np.array([[0.1], [0.3], [0.2], [0.1]], dtype=np.float32)  # y = v * z = 0, .3, .4, .3
    cloud = depth_to_cloud(
        DepthMap.from_raw(dc, Kc),
        cfg=CloudConfig(n_points=10, y_abs_max_m=0.35),
        rng=np.random.default_rng(0),
    )
    assert sorted(cloud.pixels_uv[:, 1].tolist()) == [0, 1, 3]
    # z_min strict
    cloud = depth_to_cloud(
        DepthMap.from_raw(dc, Kc), cfg=CloudConfig(n_points=10, z_min_m=0.1), rng=np.random.default_rng(0)
    )
    assert sorted(cloud.pixels_uv[:, 1].tolist()) == [1, 2]


def test_invalid_pixels_are_never_sampled():
    rng = np.random.default_rng(3)
    d = rng.uniform(0.3, 1.0, (100, 100)).astype(np.float32)
    mask = rng.random((100, 100)) < 0.5
    depth = DepthMap(depth_m=np.where(mask, d, 0).astype(np.float32), valid_mask=mask, intrinsics=K_SMALL)
    cloud = depth_to_cloud(depth, cfg=CloudConfig(n_points=3000), rng=np.random.default_rng(0))
    assert mask[cloud.pixels_uv[:, 1], cloud.pixels_uv[:, 0]].all()


def test_sampling_is_without_replacement():
    depth = two_population_depth(0.3, 1.0)
    cloud = depth_to_cloud(depth, cfg=CloudConfig(n_points=6000), rng=np.random.default_rng(0))
    assert len(cloud) == 6000
    assert np.unique(cloud.pixels_uv, axis=0).shape[0] == 6000


def test_fewer_valid_points_than_requested_keeps_all_without_padding():
    depth = two_population_depth(0.3, 1.0)  # 10 000 valid pixels
    cloud = depth_to_cloud(depth, cfg=CloudConfig(n_points=20_000), rng=np.random.default_rng(0))
    assert len(cloud) == 10_000
    assert np.unique(cloud.pixels_uv, axis=0).shape[0] == 10_000


def test_inv_depth_mass_ratio_small_sample():
    # n << N: each draw is near with probability N w_near / (N w_near + N w_far)
    depth = two_population_depth(0.3, 1.0)
    w = math.exp(1 / 0.3 - 1 / 1.0)  # ~10.3
    expected = w / (w + 1)
    fracs = []
    for seed in range(40):
        cloud = depth_to_cloud(depth, cfg=CloudConfig(n_points=50), rng=np.random.default_rng(seed))
        fracs.append(np.mean(cloud.pixels_uv[:, 0] < 50))
    # 2000 draws in all: standard error ~ sqrt(p (1 - p) / 2000) ~ 0.0063
    assert abs(np.mean(fracs) - expected) < 0.02


def test_inv_depth_mass_matches_wallenius_expectation():
    # n comparable to N: the near population is depleted; the mean follows Wallenius' distribution
    depth = two_population_depth(0.3, 1.0)
    n = 6000
    expected = wallenius_mean_near(5000, 5000, math.exp(1 / 0.3), math.exp(1 / 1.0), n)
    counts = [
        np.sum(
            depth_to_cloud(depth, cfg=CloudConfig(n_points=n), rng=np.random.default_rng(s)).pixels_uv[:, 0]
            < 50
        )
        for s in range(10)
    ]
    assert 4500 < expected < 5000  # far from both uniform (3000) and proportional (5470 > 5000) sampling
    assert abs(np.mean(counts) - expected) < 0.003 * n
    # and the uniform sampler has no preference
    uni = [
        np.sum(
            depth_to_cloud(
                depth, cfg=CloudConfig(n_points=n, sampling="uniform"), rng=np.random.default_rng(s)
            ).pixels_uv[:, 0]
            < 50
        )
        for s in range(10)
    ]
    assert abs(np.mean(uni) - n / 2) < 0.01 * n


def test_softmax_is_stable_for_tiny_depths():
    d = np.full((100, 100), 0.5, dtype=np.float32)
    d[:, :50] = 0.001  # 1/d = 1000: exp would overflow without the max subtraction
    cloud = depth_to_cloud(
        DepthMap.from_raw(d, K_SMALL, min_m=1e-4), cfg=CloudConfig(n_points=100), rng=np.random.default_rng(0)
    )
    assert len(cloud) == 100 and np.isfinite(cloud.points_cam_m).all()
    assert np.all(cloud.pixels_uv[:, 0] < 50)  # weight ratio e^998: only near pixels


def test_sample_pixels_direct():
    z = np.array([0.3, 0.3, 1.0, 1.0, 1.0])
    idx = sample_pixels(z, 10, sampling="inv_depth_mass", rng=np.random.default_rng(0))
    np.testing.assert_array_equal(idx, np.arange(5))
    idx = sample_pixels(z, 3, sampling="uniform", rng=np.random.default_rng(0))
    assert idx.shape == (3,) and np.unique(idx).size == 3 and np.all(np.diff(idx) > 0)


def test_determinism_with_seed():
    rng = np.random.default_rng(5)
    d = rng.uniform(0.3, 1.5, (480, 640)).astype(np.float32)
    depth = DepthMap.from_raw(d, HANNES_640x480)
    a = depth_to_cloud(depth, cfg=CloudConfig(), rng=np.random.default_rng(42))
    b = depth_to_cloud(depth, cfg=CloudConfig(), rng=np.random.default_rng(42))
    c = depth_to_cloud(depth, cfg=CloudConfig(), rng=np.random.default_rng(43))
    np.testing.assert_array_equal(a.points_cam_m, b.points_cam_m)
    np.testing.assert_array_equal(a.pixels_uv, b.pixels_uv)
    assert not np.array_equal(a.pixels_uv, c.pixels_uv)


def test_empty_depth_gives_empty_cloud():
    depth = DepthMap.from_raw(np.zeros((100, 100), np.float32), K_SMALL)
    cloud = depth_to_cloud(depth, cfg=CloudConfig(), rng=np.random.default_rng(0))
    assert len(cloud) == 0 and cloud.points_cam_m.shape == (0, 3)


def test_exception_image_size_mismatch():
    depth = two_population_depth(0.3, 1.0)
    with pytest.raises(ShapeError, match="image_rgb_u8"):
        depth_to_cloud(
            depth, np.zeros((10, 10, 3), np.uint8), cfg=CloudConfig(), rng=np.random.default_rng(0)
        )


@pytest.mark.parametrize(
    "kwargs, field",
    [
        ({"n_points": 0}, "n_points"),
        ({"n_points": 2.5}, "n_points"),
        ({"z_min_m": -0.1}, "z_min_m"),
        ({"z_max_m": 0.0}, "z_max_m"),
        ({"x_abs_max_m": 0.0}, "x_abs_max_m"),
        ({"y_abs_max_m": -1.0}, "y_abs_max_m"),
        ({"sampling": "farthest"}, "sampling"),
    ],
)
def test_exception_config(kwargs, field):
    with pytest.raises(ConfigError, match=rf"^cloud\.{field}: expected .+, got "):
        CloudConfig(**kwargs)
