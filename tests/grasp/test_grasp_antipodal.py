"""Tests of the ``antipodal`` generator on ray-cast single-view tabletop scenes (see conftest.py)."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from grasp_scenes import RIGHT, UP, Scene, build_scene, make_box, make_sphere

from byogg.errors import ConfigError
from byogg.grasp import (
    GRASP,
    AntipodalConfig,
    AntipodalGraspGenerator,
    GraspGenerator,
    ParallelJawGripper,
    select_grasps,
)
from byogg.types import GraspSet, PointCloud

GRIPPER = ParallelJawGripper()
TOLERANCE_POINTS = AntipodalConfig().collision_tolerance_points


# ----------------------------------------------------------------------------- helpers
def brute_force_collisions(
    points: np.ndarray, grasps: GraspSet, g: ParallelJawGripper = GRIPPER
) -> np.ndarray:
    """Points inside the finger and palm boxes of each grasp, from the box dimensions only."""
    T = grasps.poses()
    out = np.zeros(len(grasps), dtype=int)
    for i in range(len(grasps)):
        x, y, z = ((points - T[i, :3, 3]) @ T[i, :3, :3]).T  # gripper frame: x = b, y = a x b, z = a
        w = grasps.widths_m[i]
        in_fingers = (
            (np.abs(y) <= g.finger_width_m / 2)
            & (z >= g.finger_base_z_m)
            & (z <= g.finger_tip_z_m)
            & (np.abs(x) >= w / 2)
            & (np.abs(x) <= w / 2 + g.finger_thickness_m)
        )
        in_palm = (
            (np.abs(x) <= g.palm_width_m / 2)
            & (np.abs(y) <= g.palm_depth_m / 2)
            & (z >= g.palm_base_z_m)
            & (z <= g.finger_base_z_m)
        )
        out[i] = np.sum(in_fingers | in_palm)
    return out


def face_normal_angles(grasps: GraspSet, box) -> np.ndarray:
    """Angle (degrees) between each baseline and the nearest face normal of the box."""
    return np.degrees(np.arccos(np.clip(np.abs(grasps.baselines @ box.axes).max(axis=1), 0, 1)))


def check_invariants(grasps: GraspSet) -> None:
    n = len(grasps)
    assert grasps.contacts_m.shape == (n, 3) and grasps.contacts_m.dtype == np.float64
    np.testing.assert_allclose(np.linalg.norm(grasps.approaches, axis=1), 1.0, atol=1e-9)
    np.testing.assert_allclose(np.linalg.norm(grasps.baselines, axis=1), 1.0, atol=1e-9)
    np.testing.assert_allclose(np.einsum("ij,ij->i", grasps.approaches, grasps.baselines), 0.0, atol=1e-9)
    assert np.all(grasps.widths_m > 0) and np.all(grasps.widths_m <= GRIPPER.max_width_m + 1e-12)
    assert np.all(grasps.scores >= 0) and np.all(grasps.scores <= 1)
    assert grasps.frame == "cam"
    c = grasps.convention
    assert (c.base_to_contact_m, c.base_to_centre_m, c.max_width_m) == (0.1034, 0.0584, 0.08)
    # pose convention: columns [b, a x b, a], origin c + w/2 b - 0.1034 a
    T = grasps.poses()
    np.testing.assert_allclose(T[:, :3, 2], grasps.approaches)
    np.testing.assert_allclose(
        T[:, :3, 3],
        grasps.contacts_m + 0.5 * grasps.widths_m[:, None] * grasps.baselines - 0.1034 * grasps.approaches,
    )


def check_common(scene: Scene, grasps: GraspSet, *, min_count: int = 20, obj: int = 0) -> np.ndarray:
    """Checks every scene shares; returns the distance of each contact to the object's surface."""
    assert len(grasps) >= min_count
    check_invariants(grasps)
    sdf = scene.object_sdf(grasps.contacts_m)
    dist = np.abs(sdf[:, obj])
    assert dist.max() < 0.015, "every contact within 1.5 cm of the object surface"
    assert np.all(np.argmin(np.abs(sdf), axis=1) == obj), "every contact nearest to the grasped object"
    assert scene.table_distance(grasps.contacts_m).min() > 0.005, "contacts are not on the table"
    # approach from the camera side
    ray = grasps.centres_m() / np.linalg.norm(grasps.centres_m(), axis=1, keepdims=True)
    assert np.einsum("ij,ij->i", grasps.approaches, ray).min() > math.cos(math.radians(80.5))
    # the other contact lies on the object too
    other = grasps.contacts_m + grasps.widths_m[:, None] * grasps.baselines
    assert np.abs(scene.object_sdf(other)[:, obj]).max() < 0.015
    # no collisions with the cloud, re-checked from the box dimensions
    hits = brute_force_collisions(scene.cloud.points_cam_m.astype(np.float64), grasps)
    assert hits.max() <= TOLERANCE_POINTS
    return dist


# ----------------------------------------------------------------------------- protocol / registry
def test_protocol_and_registry(generator):
    assert "antipodal" in GRASP.names()
    assert isinstance(generator, GraspGenerator)
    assert isinstance(generator, AntipodalGraspGenerator)
    assert GRASP.get_config_cls("antipodal") is AntipodalConfig
    gen = GRASP.create("antipodal", friction_coef=0.5, n_seeds=64)
    assert gen.cfg.friction_coef == 0.5 and gen.cfg.n_seeds == 64
    assert GRASP.entry("antipodal").summary.startswith("analytic antipodal parallel-jaw grasps")


@pytest.mark.parametrize(
    "kwargs, field",
    [
        ({"friction_coef": 0.0}, "friction_coef"),
        ({"n_seeds": 0}, "n_seeds"),
        ({"depth_steps_m": (0.0, 0.06)}, "depth_steps_m"),
        ({"depth_steps_m": (0.02, 0.01)}, "depth_steps_m"),
        ({"approaches": ("ray", "sideways")}, "approaches"),
        ({"max_approach_angle_rad": 2.0}, "max_approach_angle_rad"),
        ({"first_score_threshold": 1.5}, "first_score_threshold"),
        ({"max_farthest_points": 300}, "max_farthest_points"),
        ({"gripper": {"finger_width": 0.02}}, "gripper"),
        ({"workers": 0}, "workers"),
    ],
)
def test_exception_config(kwargs, field):
    with pytest.raises(ConfigError, match=field):
        AntipodalConfig(**kwargs)


def test_config_accepts_a_gripper_mapping():
    cfg = AntipodalConfig(gripper={"palm_width_m": 0.09})
    assert cfg.gripper == ParallelJawGripper(palm_width_m=0.09)
    assert GRASP.make_config("antipodal", {"gripper": {"palm_width_m": 0.09}}).gripper.palm_width_m == 0.09


# ----------------------------------------------------------------------------- degenerate inputs
@pytest.mark.parametrize("n", [0, 1, 10, 49])
def test_empty_or_tiny_cloud_gives_empty_set(generator, n):
    pts = np.random.default_rng(0).uniform(-0.1, 0.1, (n, 3)).astype(np.float32) + np.float32([0, 0, 0.5])
    grasps = generator.generate(PointCloud(points_cam_m=pts), rng=np.random.default_rng(0))
    assert isinstance(grasps, GraspSet) and len(grasps) == 0
    assert grasps.contacts_m.shape == (0, 3)


def test_table_only_gives_no_grasps(generator):
    scene = build_scene([], seed=11)
    assert len(generator.generate(scene.cloud, rng=np.random.default_rng(0))) == 0


# ----------------------------------------------------------------------------- objects
def test_cylinder(cylinder_scene, cylinder_grasps):
    g = cylinder_grasps
    check_common(cylinder_scene, g)
    cyl = cylinder_scene.objects[0]
    # widths: the diameter (0.07) plus the extra opening (0.005), never more than 0.08
    assert np.all(g.widths_m >= 0.065) and np.all(g.widths_m <= 0.08)
    assert abs(np.median(g.widths_m) - 0.075) < 0.003
    # antipodal: baselines orthogonal to the axis (within the friction cone, atan(0.4) = 21.8 deg,
    # plus 2 deg of estimation), through the axis
    assert np.abs(g.baselines @ cyl.axis).max() < math.sin(math.atan(0.4) + math.radians(2))
    assert np.median(np.abs(g.baselines @ cyl.axis)) < math.sin(math.radians(10))
    mid = g.contacts_m + 0.5 * g.widths_m[:, None] * g.baselines
    q = mid - cyl.base
    radial = np.linalg.norm(q - (q @ UP)[:, None] * UP, axis=1)
    assert radial.max() < 0.015 and np.median(radial) < 0.006


def test_box(box_scene, box_grasps):
    g = box_grasps
    check_common(box_scene, g)
    box = box_scene.objects[0]
    # baselines along a face normal of the box: within the friction cone for most; the cone is
    # tested in two planes (across the pad, along the approach), so a few combine to a bit more
    ang = face_normal_angles(g, box)
    alpha = math.degrees(math.atan(0.4))
    assert np.median(ang) < 10 and np.percentile(ang, 90) < alpha + 3 and ang.max() < alpha + 10
    # closing across the 5 cm box: 5 cm + 5 mm
    assert abs(np.median(g.widths_m) - 0.055) < 0.004 and g.widths_m.max() <= 0.08


def test_sphere(sphere_scene, sphere_grasps):
    g = sphere_grasps
    check_common(sphere_scene, g)
    sph = sphere_scene.objects[0]
    # the closing line passes near the centre and the opening is the diameter (0.074) + margin
    mid = g.contacts_m + 0.5 * g.widths_m[:, None] * g.baselines
    off = mid - sph.centre
    off_line = np.linalg.norm(off - (off @ g.baselines.T).diagonal()[:, None] * g.baselines, axis=1)
    assert np.median(off_line) < 0.01
    assert np.all(g.widths_m >= 0.06) and np.median(g.widths_m) > 0.072


def test_wide_box_gets_no_grasp_across_its_wide_dimension(wide_box_scene, wide_box_grasps):
    g = wide_box_grasps
    check_common(wide_box_scene, g)
    # 0.12 m along RIGHT, 0.05 m along FORWARD: every grasp closes across the 5 cm dimension
    assert np.abs(g.baselines @ RIGHT).max() < 0.5
    assert g.widths_m.max() < 0.07


def test_clutter_covers_every_object(clutter_scene, clutter_grasps):
    g = clutter_grasps
    assert 50 <= len(g) <= 200
    check_invariants(g)
    sdf = clutter_scene.object_sdf(g.contacts_m)
    owner = np.argmin(np.abs(sdf), axis=1)
    assert np.abs(sdf).min(axis=1).max() < 0.015
    assert np.all(np.bincount(owner, minlength=3) >= 3)
    assert clutter_scene.table_distance(g.contacts_m).min() > 0.005
    hits = brute_force_collisions(clutter_scene.cloud.points_cam_m.astype(np.float64), g)
    assert hits.max() <= TOLERANCE_POINTS


def test_without_a_table(generator):
    scene = build_scene([make_sphere()], seed=12, table=False)
    g = generator.generate(scene.cloud, rng=np.random.default_rng(0))
    assert len(g) >= 20
    check_invariants(g)
    assert np.abs(scene.object_sdf(g.contacts_m)[:, 0]).max() < 0.015


def test_wall_behind_the_objects_is_not_grasped(generator):
    # a wall 12 cm behind the table centre fills the top of the image; its visible strips between
    # the objects' occlusion shadows must not look like graspable objects
    scene = build_scene(
        [make_sphere(right_m=-0.08), make_box(right_m=0.06, yaw_rad=0.4)], seed=14, wall_forward_m=0.12
    )
    assert (scene.seg == -3).mean() > 0.1
    g = generator.generate(scene.cloud, rng=np.random.default_rng(0))
    assert len(g) >= 20
    sdf = np.abs(scene.object_sdf(g.contacts_m))
    assert sdf.min(axis=1).max() < 0.015
    assert np.all(np.bincount(np.argmin(sdf, axis=1), minlength=2) >= 3)


def test_determinism(cylinder_scene, generator, cylinder_grasps):
    again = generator.generate(cylinder_scene.cloud, rng=np.random.default_rng(0))
    assert len(again) >= 20
    for f in ("contacts_m", "approaches", "baselines", "widths_m", "scores"):
        np.testing.assert_array_equal(getattr(again, f), getattr(cylinder_grasps, f))
    other = generator.generate(cylinder_scene.cloud, rng=np.random.default_rng(1))
    assert len(other) != len(again) or not np.array_equal(other.contacts_m, again.contacts_m)


def test_friction_cone_restricts_baselines(box_scene, box_grasps):
    # a small friction coefficient leaves baselines closer to the box's face normals
    gen = AntipodalGraspGenerator(AntipodalConfig(friction_coef=0.1))
    g = gen.generate(box_scene.cloud, rng=np.random.default_rng(0))
    box = box_scene.objects[0]
    assert len(g) >= 20
    tight, loose = face_normal_angles(g, box), face_normal_angles(box_grasps, box)
    assert np.percentile(tight, 90) < np.percentile(loose, 90)
    assert np.percentile(tight, 90) < math.degrees(math.atan(0.1)) + 6


def test_narrow_palm_config_is_used(clutter_scene):
    cfg = dataclasses.replace(AntipodalConfig(), gripper=ParallelJawGripper(palm_width_m=0.09))
    g = AntipodalGraspGenerator(cfg).generate(clutter_scene.cloud, rng=np.random.default_rng(0))
    assert len(g) >= 50
    hits = brute_force_collisions(clutter_scene.cloud.points_cam_m.astype(np.float64), g, cfg.gripper)
    assert hits.max() <= TOLERANCE_POINTS


def test_only_ray_approaches():
    scene = build_scene([make_box(yaw_rad=0.3)], seed=13)
    g = AntipodalGraspGenerator(AntipodalConfig(approaches=("ray",))).generate(
        scene.cloud, rng=np.random.default_rng(0)
    )
    assert len(g) >= 10
    check_invariants(g)
    ray = g.centres_m() / np.linalg.norm(g.centres_m(), axis=1, keepdims=True)
    assert np.einsum("ij,ij->i", g.approaches, ray).min() > math.cos(math.radians(10))


# ----------------------------------------------------------------------------- selection
def test_select_grasps_spreads_then_fills_by_score():
    rng = np.random.default_rng(0)
    centres = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0]], float)
    contacts = np.concatenate([c + 0.01 * rng.standard_normal((30, 3)) for c in centres])
    scores = np.concatenate([np.full(30, 0.9), np.full(30, 0.5), np.full(30, 0.3)])
    scores[5] = 0.95
    idx = select_grasps(
        contacts, scores, max_farthest_points=3, max_grasps=10, first_threshold=0.25, second_threshold=0.2
    )
    assert idx.size == 10 and np.unique(idx).size == 10
    assert idx[0] == 5  # starts from the best
    assert sorted(int(i) // 30 for i in idx[:3]) == [0, 1, 2]  # one per cluster first
    fill = idx[3:]
    assert np.all(np.diff(scores[fill]) <= 0)
    # thresholds
    idx = select_grasps(
        contacts, scores, max_farthest_points=3, max_grasps=200, first_threshold=0.6, second_threshold=0.4
    )
    assert np.all(scores[idx] >= 0.4) and idx.size == 60
    assert (
        select_grasps(
            contacts, scores, max_farthest_points=3, max_grasps=5, first_threshold=1.0, second_threshold=1.0
        ).size
        == 0
    )


def _envelope_lowest_m(grasps: GraspSet, envelope) -> np.ndarray:
    """(N,) height above the true table of the lowest corner of a hand envelope ``(hx, hy, z0, z1)`` about each
    grasp centre (grasp frame: x = b, y = a x b, z = a)."""
    from grasp_scenes import TABLE_HEIGHT_M

    hx, hy, z0, z1 = envelope
    signs = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (0, 1)], dtype=np.float64)
    local = np.column_stack([signs[:, 0] * hx, signs[:, 1] * hy, np.where(signs[:, 2] > 0, z1, z0)])  # (8, 3)
    T = grasps.poses()
    centre = T[:, :3, 3] + GRIPPER.base_to_contact_m * T[:, :3, 2]
    pts = centre[:, None, :] + np.einsum("nij,kj->nki", T[:, :3, :3], local)
    return (pts @ UP + TABLE_HEIGHT_M).min(axis=1)


def test_hand_envelope_keeps_an_open_hand_off_the_table(box_scene, box_grasps):
    """With the envelope of a wide open hand (the simulated Hannes: fingers fanned 13 cm from the grasp centre),
    no grasp on the 5 cm box puts that hand into the table; many of the gripper-only grasps would."""
    env = (0.13, 0.045, -0.061, 0.014)
    inlier = AntipodalConfig().table_inlier_m
    assert (_envelope_lowest_m(box_grasps, env) < 0.0).sum() >= 20
    g = AntipodalGraspGenerator(AntipodalConfig(hand_envelope_m=env)).generate(
        box_scene.cloud, rng=np.random.default_rng(0)
    )
    check_common(box_scene, g, min_count=10)
    # the support plane is fitted to noisy points: allow its error (well under the 1 cm inlier threshold)
    assert _envelope_lowest_m(g, env).min() >= inlier - 0.004


@pytest.mark.parametrize(
    "env",
    [(0.1, 0.04, 0.02, 0.01), (0.0, 0.04, -0.05, 0.01), (0.1, 0.04, -0.05), (0.1, 0.04, -0.05, float("nan"))],
)
def test_hand_envelope_rejects_bad_values(env):
    with pytest.raises(ConfigError, match="hand_envelope_m"):
        AntipodalConfig(hand_envelope_m=env)
