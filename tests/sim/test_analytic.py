"""Tests of the analytic RGB-D ray-caster (byogg.sim.analytic)."""

from __future__ import annotations

import numpy as np
import pytest

from byogg.errors import ConfigError, ShapeError
from byogg.geometry.camera import Intrinsics
from byogg.geometry.se3 import axis_angle_from_matrix, inverse, make_T, rot_x
from byogg.sim.analytic import (
    Box,
    Cylinder,
    Plane,
    Scene,
    Sphere,
    Texture,
    approach_trajectory,
    cast_ray,
    look_at,
    make_demo_scene,
    render,
)

K_QVGA = Intrinsics(fx=300.0, fy=300.0, cx=159.5, cy=119.5, width_px=320, height_px=240)


@pytest.fixture(scope="module")
def demo():
    return make_demo_scene(np.random.default_rng(7))


@pytest.fixture(scope="module")
def tex():
    return Texture.random(np.random.default_rng(0), kind="blobs")


def _bilinear(img: np.ndarray, u: np.ndarray, v: np.ndarray) -> np.ndarray:
    x0, y0 = np.floor(u).astype(int), np.floor(v).astype(int)
    fx, fy = u - x0, v - y0
    a = img[y0, x0] * (1 - fx) + img[y0, x0 + 1] * fx
    b = img[y0 + 1, x0] * (1 - fx) + img[y0 + 1, x0 + 1] * fx
    return a * (1 - fy) + b * fy


def test_smoke_shapes(demo):
    rgb, depth, seg = render(demo.scene, K_QVGA, np.eye(4))
    assert rgb.shape == (240, 320, 3) and rgb.dtype == np.uint8
    assert depth.shape == (240, 320) and depth.dtype == np.float32
    assert seg.shape == (240, 320) and seg.dtype == np.int32
    assert set(np.unique(seg)) <= set(range(-1, len(demo.scene.primitives)))
    assert np.all((depth > 0) == (seg >= 0))
    gray = rgb.astype(float).mean(axis=2)
    assert rgb.std() > 10 and np.abs(np.diff(gray, axis=1)).mean() > 2.0  # textured, not flat


def test_feature_exact_depths(tex):
    """Depth is z-depth: a fronto-parallel plane gives a constant depth, a sphere its front distance."""
    wall = Plane(T_world_obj=make_T(t=np.array([0.0, 0.0, 1.5])), texture=tex)
    ball = Sphere(T_world_obj=make_T(t=np.array([0.0, 0.0, 0.8])), radius_m=0.1, texture=tex)
    box = Box(T_world_obj=make_T(t=np.array([-0.2, 0.0, 0.6])), half_size_m=(0.03, 0.03, 0.05), texture=tex)
    cyl = Cylinder(
        T_world_obj=make_T(rot_x(np.pi / 2), np.array([0.2, 0.0, 0.7])),
        radius_m=0.04,
        half_height_m=0.05,
        texture=tex,
    )
    scene = Scene(primitives=(wall, ball, box, cyl))
    _, depth, seg = render(scene, K_QVGA, np.eye(4))
    corner = (5, 5)
    assert seg[corner] == 0 and depth[corner] == pytest.approx(1.5, abs=1e-6)
    assert seg[120, 160] == 1
    # Ray of pixel (160, 120): t (x, y, 1) with x = y = 0.5 / 300; near root of |t r - c|^2 = R^2.
    x = y = 0.5 / 300.0
    a = x * x + y * y + 1.0
    zc = (1.6 - np.sqrt(1.6**2 - 4 * a * (0.8**2 - 0.1**2))) / (2 * a)
    assert depth[120, 160] == pytest.approx(zc, abs=1e-6)
    u_box = int(round(300.0 * -0.2 / 0.55 + 159.5))
    assert seg[120, u_box] == 2 and depth[120, u_box] == pytest.approx(0.6 - 0.05, abs=1e-6)
    # Cylinder axis along camera y (local z rotated); its front at z = 0.7 - r on its axis line.
    u_cyl = int(round(300.0 * 0.2 / 0.66 + 159.5))
    assert seg[120, u_cyl] == 3
    x = (u_cyl - 159.5) / 300.0
    # Solve (t x - 0.2)^2 + (t - 0.7)^2 = r^2 for the near root.
    a, b, c = x * x + 1, -2 * (0.2 * x + 0.7), 0.2**2 + 0.7**2 - 0.04**2
    t_near = (-b - np.sqrt(b * b - 4 * a * c)) / (2 * a)
    assert depth[120, u_cyl] == pytest.approx(t_near, abs=1e-5)


def test_geometric_consistency(demo):
    """Points unprojected from frame k's depth, moved to frame 0 with the GT poses, land on frame 0's depth."""
    rng = np.random.default_rng(1)
    poses = demo.trajectory(rng, n_frames=20)
    _, d0, _ = render(demo.scene, K_QVGA, poses[0])
    for k in (5, 12, 19):
        _, dk, _ = render(demo.scene, K_QVGA, poses[k])
        v, u = np.nonzero(dk > 0)
        pick = rng.choice(len(u), size=3000, replace=False)
        uv = np.stack([u[pick], v[pick]], 1).astype(np.float64)
        X_k = K_QVGA.unproject(uv, dk[v[pick], u[pick]].astype(np.float64))
        X_0 = (inverse(poses[0]) @ poses[k] @ np.c_[X_k, np.ones(len(X_k))].T).T[:, :3]
        uv0, z0 = K_QVGA.project(X_0)
        inside = (uv0[:, 0] > 1) & (uv0[:, 0] < 318) & (uv0[:, 1] > 1) & (uv0[:, 1] < 238)
        assert inside.sum() > 500
        d_interp = _bilinear(d0.astype(np.float64), uv0[inside, 0], uv0[inside, 1])
        err = np.abs(d_interp - z0[inside])
        # Non-occluded points agree to bilinear-interpolation precision; occluded/edge points are a minority.
        assert np.median(err) < 2e-4
        assert np.mean(err < 2e-3) > 0.8
        # Exact check with the analytic caster: from camera 0, nothing lies behind a rendered surface point.
        C0 = poses[0][:3, 3]
        for X in X_0[inside][:60]:
            t, _ = cast_ray(demo.scene, C0, X - C0)
            assert t <= 1.0 + 1e-6


def test_approach_trajectory_properties(demo):
    n = 45
    poses = demo.trajectory(np.random.default_rng(3), n_frames=n, standoff_m=0.03, roll_rad=0.4)
    assert len(poses) == n
    np.testing.assert_array_equal(poses[0], np.eye(4))
    for T in poses:
        R = T[:3, :3]
        np.testing.assert_allclose(R.T @ R, np.eye(3), atol=1e-9)
        assert np.linalg.det(R) == pytest.approx(1.0, abs=1e-9)
    g = demo.target.grasp_point_m
    end = poses[-1][:3, 3]
    assert abs(np.linalg.norm(end - g) - 0.03) < 0.005  # within ~3 cm of the grasp point
    assert np.linalg.norm(poses[0][:3, 3] - g) == pytest.approx(demo.start_distance_m, abs=1e-6)
    # The final optical axis points at the grasp point (within the tremor).
    axis = poses[-1][:3, 2]
    cosang = axis @ (g - end) / np.linalg.norm(g - end)
    assert cosang > np.cos(np.deg2rad(3.0))
    # Minimum-jerk: slow at both ends, fastest in the middle.
    steps = np.linalg.norm(np.diff([T[:3, 3] for T in poses], axis=0), axis=1)
    assert steps[0] < 0.2 * steps.max() and steps[-1] < 0.2 * steps.max()
    assert 0.3 * n < np.argmax(steps) < 0.7 * n
    # There is a rotation about the optical axis (roll), not only a look-at.
    _, angle = axis_angle_from_matrix(poses[-1][:3, :3])
    assert angle > 0.3


def test_approach_trajectory_deterministic_and_validated(demo):
    g = demo.target.grasp_point_m
    a = approach_trajectory(g, rng=np.random.default_rng(5))
    b = approach_trajectory(g, rng=np.random.default_rng(5))
    assert all(np.array_equal(x, y) for x, y in zip(a, b, strict=True))
    smooth = approach_trajectory(g, tremor_m=0.0, tremor_rad=0.0)
    assert len(smooth) == 45
    with pytest.raises(ConfigError, match="rng"):
        approach_trajectory(g)  # a tremor needs an explicit generator
    with pytest.raises(ConfigError, match="n_frames"):
        approach_trajectory(g, n_frames=1, rng=np.random.default_rng(0))
    with pytest.raises(ConfigError, match="standoff_m"):
        approach_trajectory(g, standoff_m=10.0, rng=np.random.default_rng(0))


def test_make_demo_scene_target_visible(demo):
    info = demo.target
    uv, z = K_QVGA.project(info.grasp_point_m[None, :])
    u, v = np.rint(uv[0]).astype(int)
    _, depth, seg = render(demo.scene, K_QVGA, np.eye(4))
    assert seg[v, u] == info.index
    assert depth[v, u] == pytest.approx(z[0], abs=3e-3)
    assert 0.1 < u / 320 < 0.9 and 0.1 < v / 240 < 0.9
    assert np.linalg.norm(info.grasp_point_m) == pytest.approx(0.45, abs=1e-6)
    assert np.linalg.norm(info.normal) == pytest.approx(1.0)
    assert info.normal @ info.grasp_point_m < 0  # the surface faces the camera
    # The table frame is z up: the camera of frame 0 is above the table, looking down at it.
    T_table_cam0 = demo.T_table_world
    assert T_table_cam0[2, 3] > 0.05 and T_table_cam0[:3, 2][2] < 0


def test_demo_scene_deterministic():
    a = make_demo_scene(np.random.default_rng(11))
    b = make_demo_scene(np.random.default_rng(11))
    ra = render(a.scene, K_QVGA, np.eye(4))[0]
    rb = render(b.scene, K_QVGA, np.eye(4))[0]
    np.testing.assert_array_equal(ra, rb)
    np.testing.assert_array_equal(a.target.grasp_point_m, b.target.grasp_point_m)
    for kind in ("box", "cylinder", "sphere"):
        assert make_demo_scene(np.random.default_rng(1), target_kind=kind).target.kind == kind


def test_scene_transformed_equivalence(demo):
    """Rendering a scene moved by T from a camera moved by T gives the same image."""
    T = make_T(rot_x(0.3), np.array([0.1, -0.2, 0.05]))
    cam = look_at([0.02, 0.01, 0.0], demo.target.centre_m)
    a = render(demo.scene, K_QVGA, cam)
    b = render(demo.scene.transformed(T), K_QVGA, T @ cam)
    np.testing.assert_allclose(a[1], b[1], atol=1e-5)
    np.testing.assert_array_equal(a[2], b[2])
    assert np.mean(np.abs(a[0].astype(int) - b[0].astype(int))) < 0.5


def test_texture_kinds_and_antialiasing():
    rng = np.random.default_rng(2)
    for kind in ("blobs", "noise", "checker"):
        t = Texture.random(rng, kind=kind)
        assert t.kind == kind and t.mips[0].shape == (512, 512)
        assert 0.0 <= t.mips[0].min() and t.mips[0].max() <= 1.0
        u = rng.uniform(-1, 1, 4000)
        v = rng.uniform(-1, 1, 4000)
        fine = t.sample(u, v, np.full(4000, 1e-5))
        coarse = t.sample(u, v, np.full(4000, 1.0))  # footprint >> period: the tile average
        assert fine.std() > 0.1
        assert coarse.std() < 0.02
        assert coarse.mean() == pytest.approx(float(t.mips[0].mean()), abs=0.02)
        # Periodic: shifting by one period gives the same values.
        np.testing.assert_allclose(t.sample(u + t.period_m, v, np.full(4000, 1e-5)), fine, atol=1e-4)


def test_noise_and_exceptions(demo, tex):
    clean = render(demo.scene, K_QVGA, np.eye(4))[0]
    noisy = render(demo.scene, K_QVGA, np.eye(4), rng=np.random.default_rng(0), noise_std_u8=3.0)[0]
    diff = noisy.astype(float) - clean.astype(float)
    assert 2.0 < diff.std() < 4.0
    with pytest.raises(ConfigError, match="rng"):
        render(demo.scene, K_QVGA, np.eye(4), noise_std_u8=1.0)
    with pytest.raises(ShapeError):
        render(demo.scene, K_QVGA, np.eye(3))
    with pytest.raises(ConfigError, match="size_px"):
        Texture.random(np.random.default_rng(0), size_px=100)
    with pytest.raises(ConfigError, match="radius_m"):
        Sphere(T_world_obj=np.eye(4), radius_m=-1.0, texture=tex)
    with pytest.raises(ConfigError, match="target_kind"):
        make_demo_scene(np.random.default_rng(0), target_kind="torus")
