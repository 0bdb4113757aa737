"""The simulated user's reach: minimum jerk, orientation, disturbances, feasibility against a scene, rejection of
reaches a user would not make (too close to other objects, too low, target occluded)."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from byogg.errors import ConfigError
from byogg.geometry.camera import Intrinsics
from byogg.geometry.se3 import make_T, so3_exp
from byogg.sim.approach import (
    ApproachConfig,
    PlanStats,
    box_distance_m,
    closing_width_m,
    look_rotation,
    plan_approach,
    sample_trajectory,
    target_occlusion,
    target_surface_samples,
)
from byogg.sim.objects import PAPER_OBJECTS
from byogg.sim.scene import SceneConfig, build_scene


@pytest.mark.parametrize("z", [[0, 1, -0.3], [1, 0, -1.5], [0.2, -0.7, -0.1]])
def test_look_rotation(z):
    z = np.asarray(z, float)
    R = look_rotation(z)
    np.testing.assert_allclose(R @ R.T, np.eye(3), atol=1e-12)
    assert np.linalg.det(R) == pytest.approx(1.0)
    np.testing.assert_allclose(R[:, 2], z / np.linalg.norm(z), atol=1e-12)
    assert abs(R[2, 0]) < 1e-12  # x axis level
    assert R[2, 1] < 0  # y axis (image down) points down in the world
    Rr = look_rotation(z, roll_rad=0.3)
    np.testing.assert_allclose(Rr[:, 2], R[:, 2], atol=1e-12)
    assert np.arccos(np.clip(Rr[:, 0] @ R[:, 0], -1, 1)) == pytest.approx(0.3)


def test_trajectory_shape_timing_and_end():
    cfg = ApproachConfig()
    rng = np.random.default_rng(0)
    aim = np.array([0.0, 0.2, 0.85])
    a = np.array([0.0, 1.0, -0.3])
    a /= np.linalg.norm(a)
    contact = aim - 0.03 * a
    start = aim - 0.5 * np.array([0.1, 0.9, -0.45]) / np.linalg.norm([0.1, 0.9, -0.45])
    T, roll, nominal, params = sample_trajectory(cfg, rng, start_mj=start, aim_mj=aim, contact_mj=contact,
                                                 approach_mj=a, standoff_m=0.02)
    N = len(T)
    assert cfg.n_frames[0] <= N <= cfg.n_frames[1] and T.shape == (N, 4, 4)
    pos = T[:, :3, 3]
    assert np.linalg.norm(pos[0] - start) < 0.003  # tremor only
    end = contact - 0.02 * a
    assert np.linalg.norm(pos[-1] - end) < 0.003
    # the end looks along the approach; the start looks at the aim point
    assert T[-1, :3, 2] @ a > np.cos(np.deg2rad(2))
    d0 = (aim - pos[0]) / np.linalg.norm(aim - pos[0])
    assert T[0, :3, 2] @ d0 > np.cos(np.deg2rad(5))
    # slow end: the last 20 % of the frames move less than 5 % of the path
    step = np.linalg.norm(np.diff(nominal, axis=0), axis=1)
    tail = step[int(0.8 * len(step)) :].sum()
    assert tail < 0.05 * step.sum()
    # the wrist rotates during the reach
    assert abs(roll[-1] - roll[0]) >= np.deg2rad(cfg.wrist_roll_deg[0]) - 1e-9
    # rotations stay orthonormal
    for Tk in T:
        np.testing.assert_allclose(Tk[:3, :3] @ Tk[:3, :3].T, np.eye(3), atol=1e-9)
    assert params["n_frames"] == N


def test_trajectory_deterministic():
    cfg = ApproachConfig()
    kw = dict(start_mj=np.array([0.0, -0.3, 1.0]), aim_mj=np.array([0.0, 0.1, 0.8]),
              contact_mj=np.array([0.0, 0.07, 0.8]), approach_mj=np.array([0.0, 1.0, 0.0]), standoff_m=0.015)
    a = sample_trajectory(cfg, np.random.default_rng(4), **kw)[0]
    b = sample_trajectory(cfg, np.random.default_rng(4), **kw)[0]
    np.testing.assert_array_equal(a, b)


def test_config_validation():
    with pytest.raises(ConfigError, match="speed_warp"):
        ApproachConfig(speed_warp=1.0)
    with pytest.raises(ConfigError, match="n_frames"):
        ApproachConfig(n_frames=(5, 10), hold_frames=(3, 6))
    with pytest.raises(ConfigError, match="start_distance_m"):
        ApproachConfig(start_distance_m=(0.7, 0.35))


def test_plan_against_scene():
    pytest.importorskip("mujoco")

    K = Intrinsics(fx=300.0, fy=300.0, cx=159.5, cy=119.5, width_px=320, height_px=240)
    cfg = SceneConfig(n_objects_min=5, n_objects_max=5, targets=("mug",), texture_px=32, structure_texture_px=64)
    scene = build_scene(cfg, np.random.default_rng(2), intrinsics=K, size_wh=K.size_wh)
    acfg = ApproachConfig()
    plan = plan_approach(scene, acfg, np.random.default_rng(3))
    pos = plan.T_mj_cam[:, :3, 3]
    d_start = np.linalg.norm(pos[0] - plan.aim_mj)
    assert acfg.start_distance_m[0] - 0.005 <= d_start <= acfg.start_distance_m[1] + 0.005
    assert (pos[:, 2] > scene.table_top_z_m + acfg.min_height_m - 0.002).all()
    assert acfg.standoff_m[0] <= plan.standoff_m <= acfg.standoff_m[1]
    # the contact point is on the target: a ray from the camera's end along the optical axis hits it there
    dist, gid = scene.ray(pos[-1], plan.T_mj_cam[-1, :3, 2])
    assert scene.geom_label[gid] == 1
    assert dist == pytest.approx(plan.standoff_m, abs=0.004)
    # the mug is approached from the side
    assert np.degrees(np.arcsin(-plan.approach_mj[2])) <= 25.0 + 1e-6



# ---------------------------------------------------------------------------------------------------------
# rejection of reaches a user would not make: clearance from other objects, table margin, occlusion
# ---------------------------------------------------------------------------------------------------------


def test_box_distance():
    T = make_T(so3_exp([0.0, 0.0, np.pi / 2]), [1.0, 2.0, 3.0])  # box axes: x_box = world y, y_box = -world x
    half = np.array([0.1, 0.2, 0.3])
    pts = np.array([[1.0, 2.0, 3.0],  # centre
                    [1.0, 2.05, 3.25],  # inside
                    [1.0, 2.0, 3.5],  # 0.2 above the top face
                    [1.5, 2.0, 3.0],  # 0.3 beyond the -y_box face (half 0.2 along world x)
                    [1.0, 2.5, 3.0],  # 0.4 beyond the +x_box face (half 0.1 along world y)
                    [1.0 + 0.2 + 0.03, 2.1 + 0.04, 3.0]])  # near an edge: (0.03, 0.04) -> 0.05
    np.testing.assert_allclose(box_distance_m(pts, T, half), [0.0, 0.0, 0.2, 0.3, 0.4, 0.05], atol=1e-12)


def _clutter_scene(seed: int):
    """A cluttered tabletop (5-6 objects within 0.2 m of the target), tiny textures: fast to build."""

    K = Intrinsics(fx=150.0, fy=150.0, cx=79.5, cy=59.5, width_px=160, height_px=120)
    cfg = SceneConfig(n_objects_min=5, n_objects_max=6, targets=PAPER_OBJECTS, target_upright=True, clutter_radius_m=0.2,
                      texture_px=16, structure_texture_px=32, shadow_px=256, settle_time_s=0.6)
    return build_scene(cfg, np.random.default_rng([31, seed]), intrinsics=K, size_wh=K.size_wh)


def _min_box_distance(points: np.ndarray, scene) -> np.ndarray:
    """Distance of each point to the nearest non-target object's bounding box (closest point by clipping)."""
    best = np.full(len(points), np.inf)
    for o in scene.objects[1:]:
        R, t = o.T_mj_obj[:3, :3], o.T_mj_obj[:3, 3]
        local = (points - t) @ R
        h = np.asarray(o.model.dims_m) / 2
        best = np.minimum(best, np.linalg.norm(local - np.clip(local, -h, h), axis=1))
    return best


def _far_part(plan, final_m: float) -> np.ndarray:
    pos = plan.T_mj_cam[:, :3, 3]
    return pos[np.linalg.norm(pos - plan.contact_mj, axis=1) >= final_m]


@pytest.fixture(scope="module")
def clutter_plans():
    """For 6 cluttered scenes: (seed, scene, plan or None, the plan drawn without the new checks, stats)."""
    pytest.importorskip("mujoco")

    acfg = ApproachConfig()
    loose = replace(acfg, object_clearance_m=0.0, max_target_occluded=1.0)
    out = []
    for seed in range(6):
        scene = _clutter_scene(seed)
        stats = PlanStats()
        try:
            plan = plan_approach(scene, acfg, np.random.default_rng([7, seed]), stats=stats)
        except ConfigError:
            plan = None  # a scene too cluttered for any reach (the sequence generator then draws a new scene)
        plan_loose = plan_approach(scene, loose, np.random.default_rng([7, seed]))
        out.append((seed, scene, plan, plan_loose, stats))
    return acfg, out


def test_plans_keep_clearance_from_other_objects(clutter_plans):
    acfg, runs = clutter_plans
    assert acfg.object_clearance_m == 0.10 and acfg.final_approach_m == 0.12 and acfg.min_height_m >= 0.03
    assert sum(r[2] is not None for r in runs) >= 3
    for _, scene, plan, _, _ in runs:
        if plan is None:
            continue
        pos = plan.T_mj_cam[:, :3, 3]
        far = np.linalg.norm(pos - plan.contact_mj, axis=1) >= acfg.final_approach_m
        assert far[: len(far) // 2].all()  # only the end of the reach is exempt
        d = _min_box_distance(pos[far], scene)
        assert d.min() >= acfg.object_clearance_m, (scene.target.name, d.min())
        assert plan.params["clearance_m"] == pytest.approx(d.min(), abs=1e-9)
        # the whole path, tremor included, stays above the table by the margin
        assert (pos[:, 2] >= scene.table_top_z_m + acfg.min_height_m).all()


def test_clearance_check_has_teeth(clutter_plans):
    """The same scenes and draws without the check give reaches that pass close to other objects."""
    acfg, runs = clutter_plans
    loose_min = [float(_min_box_distance(_far_part(p, acfg.final_approach_m), scene).min()) for _, scene, _, p, _ in runs]
    assert sum(d < acfg.object_clearance_m for d in loose_min) >= 3
    assert sum(st.rejected.get("path too close to another object", 0) for *_, st in runs) >= 3


def test_planning_deterministic_and_counted(clutter_plans):
    acfg, runs = clutter_plans
    seed, scene, plan, _, stats = next(r for r in runs if r[2] is not None and r[4].n_rejected > 0)
    stats2 = PlanStats()
    again = plan_approach(scene, acfg, np.random.default_rng([7, seed]), stats=stats2)
    np.testing.assert_array_equal(again.T_mj_cam, plan.T_mj_cam)
    assert stats2 == stats and stats.draws == stats.accepted + stats.n_rejected and stats.accepted == 1
    info = plan.params["planning"]
    assert info["draws"] == plan.params["attempt"] + 1 == stats.draws
    assert info["rejected_fraction"] == pytest.approx(stats.n_rejected / stats.draws)
    failed = next(r for r in runs if r[2] is None)[4]  # a failed call still reports its draws
    assert failed.accepted == 0 and failed.n_rejected == failed.draws == acfg.max_tries


def test_target_occlusion_measure():
    """Seen from just behind another object the target is partly hidden; from above it is not."""
    pytest.importorskip("mujoco")

    scene = _clutter_scene(0)
    tgt = scene.target
    S = target_surface_samples(tgt, 64)
    # the samples lie on the target, just under its surface, spread over it
    h = np.asarray(tgt.model.dims_m) / 2
    local = (S - tgt.T_mj_obj[:3, 3]) @ tgt.T_mj_obj[:3, :3]
    assert (np.abs(local) <= h).all() and (np.ptp(local, axis=0) > h).all()
    fractions = []
    for o in scene.objects[1:]:
        d = o.T_mj_obj[:3, 3] - tgt.T_mj_obj[:3, 3]
        d[2] = 0.0
        d /= np.linalg.norm(d)
        behind = o.T_mj_obj[:3, 3] + 0.12 * d  # the other object stands between this point and the target
        behind[2] = min(o.vertices_mj()[:, 2].max(), tgt.vertices_mj()[:, 2].max()) - 0.01
        fractions.append(float(target_occlusion(scene, behind[None], S)[0]))
    assert max(fractions) > 0.3
    above = tgt.T_mj_obj[:3, 3] + np.array([0.0, 0.0, 0.5])
    assert target_occlusion(scene, above[None], S)[0] <= 0.05


def test_plans_reject_occluded_views():
    """A user looking across the table from low down: views where other objects hide the target are re-drawn."""
    pytest.importorskip("mujoco")

    acfg = ApproachConfig(object_clearance_m=0.0, max_target_occluded=0.2, start_elevation_deg=(0.0, 8.0),
                          side_elevation_deg=(0.0, 5.0), start_azimuth_jitter_deg=40.0)
    scene = _clutter_scene(0)
    stats = PlanStats()
    plan = plan_approach(scene, acfg, np.random.default_rng([7, 0]), stats=stats)
    assert stats.rejected.get("target occluded along the path", 0) >= 1
    # recount the occlusion with single rays on the frames the planner checks
    S = target_surface_samples(scene.target, acfg.occlusion_samples)
    frames = np.unique(np.linspace(0, len(plan.T_mj_cam) - 1, acfg.occlusion_check_frames).round().astype(int))
    worst = 0.0
    for k in frames:
        c = plan.T_mj_cam[k, :3, 3]
        hidden = 0
        for p in S:
            dist, gid = scene.ray(c, p - c)
            hidden += bool(gid >= 0 and dist < np.linalg.norm(p - c) - 0.001 and scene.geom_label[gid] != 1)
        worst = max(worst, hidden / len(S))
    assert worst <= acfg.max_target_occluded
    assert plan.params["max_target_occluded"] == pytest.approx(worst)


def test_new_config_validation():
    with pytest.raises(ConfigError, match="object_clearance_m"):
        ApproachConfig(object_clearance_m=-0.1)
    with pytest.raises(ConfigError, match="max_target_occluded"):
        ApproachConfig(max_target_occluded=1.5)
    with pytest.raises(ConfigError, match="occlusion_check_frames"):
        ApproachConfig(occlusion_check_frames=0)


def _single_object_scene(name: str, n_objects: int = 1, seed: int = 4):
    K = Intrinsics(fx=150.0, fy=150.0, cx=79.5, cy=59.5, width_px=160, height_px=120)
    cfg = SceneConfig(n_objects_min=n_objects, n_objects_max=n_objects, targets=(name,), target_upright=True,
                      texture_px=16, structure_texture_px=32, shadow_px=256, settle_time_s=0.4)
    return build_scene(cfg, np.random.default_rng([47, seed]), intrinsics=K, size_wh=K.size_wh)


def _contact_along(scene, a: np.ndarray) -> np.ndarray:
    aim = scene.target.aims_mj()[0]
    dist, gid = scene.ray(aim - 0.5 * a, a)
    assert scene.geom_label[gid] == scene.target.id
    return aim - 0.5 * a + dist * a


def test_closing_width_mustard_face_and_side():
    """The mustard bottle's 95 mm face does not fit the 8 cm opening; its 58 mm side does."""
    pytest.importorskip("mujoco")

    scene = _single_object_scene("mustard_bottle")
    R = scene.target.T_mj_obj[:3, :3]
    cfg = ApproachConfig()
    # object frame: x spans 95.6 mm (the wide face's normal is +-y), y spans 58.4 mm
    face_on = R @ np.array([0.0, 1.0, 0.0])
    side_on = R @ np.array([1.0, 0.0, 0.0])
    w_face = closing_width_m(scene, _contact_along(scene, face_on), face_on, cfg)
    w_side = closing_width_m(scene, _contact_along(scene, side_on), side_on, cfg)
    assert w_face == pytest.approx(0.0956, abs=0.006)
    assert w_side == pytest.approx(0.0584, abs=0.006)
    assert w_face > cfg.max_closing_width_m > w_side


def test_closing_width_blocked_by_a_neighbour():
    """A ball with another object a few millimetres beside it cannot be closed across that way."""
    pytest.importorskip("mujoco")
    import mujoco

    scene = _single_object_scene("baseball", n_objects=2)
    cfg = ApproachConfig()
    a = np.array([0.0, 1.0, -0.3]) / np.linalg.norm([0.0, 1.0, -0.3])
    horizontal = ApproachConfig(closing_angles=1)  # angle 0: e1 = a x up, horizontal
    e1 = np.cross(a, [0.0, 0.0, 1.0])
    e1 /= np.linalg.norm(e1)
    # move the other object far away: the ball alone fits (73 mm)
    other = scene.objects[1]
    q = scene.model.jnt_qposadr[scene.model.body_jntadr[other.body_id]]
    centre = scene.target.T_mj_obj[:3, 3]
    scene.data.qpos[q:q + 3] = centre + np.array([0.0, 0.0, 1.0])
    mujoco.mj_forward(scene.model, scene.data)
    c = _contact_along(scene, a)
    assert closing_width_m(scene, c, a, cfg) == pytest.approx(0.073, abs=0.006)
    assert closing_width_m(scene, c, a, horizontal) == pytest.approx(0.073, abs=0.006)
    # now put it right beside the ball, across the horizontal closing direction
    scene.data.qpos[q:q + 3] = centre + (0.0365 + 0.005 + other.model.radius_xy_m) * e1
    mujoco.mj_forward(scene.model, scene.data)
    assert closing_width_m(scene, c, a, horizontal) == np.inf
