"""The pybullet world (byogg.sim.pybullet_world): exact intrinsics, metric depth, the sequence contract, determinism."""

from __future__ import annotations

import json
from dataclasses import replace

import cv2
import numpy as np
import pytest
from click.testing import CliRunner

from byogg.cli.main import main
from byogg.cli.synth import synth
from byogg.errors import ConfigError
from byogg.geometry.camera import HANNES_640x480, Intrinsics
from byogg.geometry.se3 import inverse, make_T, rot_x, rot_y
from byogg.io.images import read_depth_png
from byogg.io.sequence import open_sequence
from byogg.sim.approach import ApproachConfig
from byogg.sim.camera_effects import camera_effects_preset
from byogg.sim.objects import CATALOGUE as MUJOCO_CATALOGUE
from byogg.sim.pybullet_world.camera import (
    project_ndc_to_px,
    projection_matrix,
    view_matrix,
    zbuffer_to_depth_m,
)
from byogg.sim.pybullet_world.catalogue import CATALOGUE, NAMED, load_object
from byogg.sim.pybullet_world.config import BulletSequenceConfig, WorldConfig
from byogg.sim.pybullet_world.scene import BulletScene, LightParams
from byogg.sim.pybullet_world.sequences import generate_sequence
from byogg.sim.pybullet_world.textures import TEXTURE_KINDS, make_texture
from byogg.sim.pybullet_world.world import _connect, load_pybullet
from byogg.sim.sequences import resolve_intrinsics

pytest.importorskip("pybullet")
pytest.importorskip("trimesh")

ODD_K = Intrinsics(fx=420.0, fy=380.0, cx=150.3, cy=131.8, width_px=320, height_px=256)
LIGHT = LightParams(direction=(0.3, -0.2, 0.9), colour=(1.0, 1.0, 1.0), distance_m=2.5, ambient=0.6, diffuse=0.4,
                    specular=0.0, shadow=False)


def _empty_scene(K: Intrinsics, max_depth_m: float = 3.0) -> BulletScene:
    pb = load_pybullet()
    return BulletScene(pb=pb, client=_connect(pb), objects=[], table_top_z_m=0.0, table_size_m=(1.0, 1.0),
                       geom_label=np.zeros(64, np.int32), light=LIGHT, K=K, near_m=0.004, far_m=8.0,
                       max_depth_m=max_depth_m)


@pytest.mark.parametrize("K", [HANNES_640x480, HANNES_640x480.scaled(320, 240), ODD_K], ids=["hannes", "half", "odd"])
def test_projection_matrix_is_opencvs_pinhole(K):
    rng = np.random.default_rng(0)
    T_world_cam = make_T(rot_y(0.3) @ rot_x(-0.4), [0.1, -0.2, 0.3])
    p_cam = np.c_[rng.uniform(-0.3, 0.3, (50, 2)), rng.uniform(0.05, 2.0, 50)]
    p_world = p_cam @ T_world_cam[:3, :3].T + T_world_cam[:3, 3]
    uv_gl = project_ndc_to_px(projection_matrix(K, 0.004, 8.0), view_matrix(T_world_cam), p_world, K)
    uv_cv, _ = K.project(p_cam)
    np.testing.assert_allclose(uv_gl, uv_cv, atol=1e-6)


@pytest.mark.parametrize("K", [HANNES_640x480, ODD_K], ids=["hannes", "odd"])
def test_rendered_points_land_on_opencvs_pixels(K, tmp_path):
    """Thin discs facing the camera render as circles centred on the projection of their centre (< 0.2 px)."""
    file_K = tmp_path / "K.txt"
    file_K.write_text(f"{K.fx} {K.fy} {K.cx} {K.cy}\n{K.width_px} {K.height_px}\n")
    K = resolve_intrinsics(file_K)  # the --camera path: an intrinsics file
    scene = _empty_scene(K)
    pb, c = scene.pb, scene.client
    T_world_cam = make_T(rot_x(0.2), [0.05, 0.1, -0.2])
    centres_cam = np.array([[0.0, 0.0, 0.5], [0.12, 0.06, 0.6], [-0.16, -0.1, 0.7], [0.2, -0.14, 0.55],
                            [-0.1, 0.12, 0.45]])
    bodies = []
    for p in centres_cam:
        vis = pb.createVisualShape(pb.GEOM_CYLINDER, radius=0.02, length=0.00005, physicsClientId=c)
        pw = T_world_cam[:3, :3] @ p + T_world_cam[:3, 3]
        q = pb.getQuaternionFromEuler([0.2, 0.0, 0.0])  # the disc's axis along the camera's optical axis
        bodies.append(pb.createMultiBody(0, -1, vis, pw.tolist(), q, physicsClientId=c))
    scene.geom_label[bodies] = np.arange(1, len(bodies) + 1)
    out = scene.render(T_world_cam)
    scene.close()
    uv, _ = K.project(centres_cam)
    for i in range(len(bodies)):
        v, u = np.nonzero(out.labels == i + 1)
        assert len(u) > 300
        err = np.hypot(u.mean() - uv[i, 0], v.mean() - uv[i, 1])
        assert err < 0.2, (i, err, (u.mean(), v.mean()), uv[i])


def test_depth_is_metric_z_to_a_tilted_plane():
    K = HANNES_640x480.scaled(320, 240)
    scene = _empty_scene(K, max_depth_m=3.0)
    pb, c = scene.pb, scene.client
    R = rot_y(np.deg2rad(25.0))  # the plane's normal is R's z axis; its face towards the camera passes z = 0.42
    centre = np.array([0.0, 0.0, 0.42]) + R @ np.array([0.0, 0.0, 0.01])
    q = pb.getQuaternionFromEuler([0.0, np.deg2rad(25.0), 0.0])
    plane = pb.createMultiBody(0, -1, pb.createVisualShape(pb.GEOM_BOX, halfExtents=[0.12, 0.12, 0.01],
                                                           physicsClientId=c), centre.tolist(), q, physicsClientId=c)
    # a wall 4 m away (beyond max_depth_m) across the top of the view; the bottom sees nothing
    wall = pb.createMultiBody(0, -1, pb.createVisualShape(pb.GEOM_BOX, halfExtents=[10, 0.5, 0.01], physicsClientId=c),
                              [0, -0.6, 4.0], physicsClientId=c)
    scene.geom_label[[plane, wall]] = [1, 2]
    out = scene.render(np.eye(4))
    scene.close()
    n = R @ np.array([0.0, 0.0, 1.0])
    v, u = np.mgrid[0:K.height_px, 0:K.width_px]
    rays = np.stack([(u - K.cx) / K.fx, (v - K.cy) / K.fy, np.ones_like(u, dtype=float)], -1)
    z_true = float(n @ np.array([0.0, 0.0, 0.42])) / (rays @ n)  # the ray's z where it meets the plane
    hit = out.labels == 1
    assert hit.mean() > 0.2 and (out.depth_m[hit] > 0).all()
    hit = cv2.erode(hit.astype(np.uint8), np.ones((5, 5), np.uint8)) > 0  # the face, not the box's rim
    err = np.abs(out.depth_m[hit] - z_true[hit])
    assert np.median(err) < 5e-5 and err.max() < 2e-4, (np.median(err), err.max())
    far, nothing = out.labels == 2, out.labels == 0
    assert far.sum() > 100 and nothing.sum() > 100
    assert (out.depth_m[far] == 0).all() and (out.depth_m[nothing] == 0).all()


def test_zbuffer_conversion_inverts_opengls_window_depth():
    n, f = 0.004, 8.0
    z = np.array([0.005, 0.03, 0.4, 2.5, 7.9])
    d = (f + n) / (f - n) / 2 - f * n / (f - n) / z + 0.5  # window depth of eye depth z
    np.testing.assert_allclose(zbuffer_to_depth_m(d, n, f), z, rtol=1e-5)
    assert zbuffer_to_depth_m(np.array([1.0]), n, f)[0] == 0.0  # the far plane: nothing there
    assert zbuffer_to_depth_m(d, n, f, max_depth_m=3.0)[-1] == 0.0


@pytest.mark.parametrize("kind", TEXTURE_KINDS)
def test_textures_tile_and_plain_is_plain(kind):
    img = make_texture(kind, 64, np.random.default_rng(3)).astype(float)
    assert img.shape == (64, 64, 3)
    colours = np.unique(img.reshape(-1, 3), axis=0)
    if kind == "plain":
        assert len(colours) == 1
        return
    assert len(colours) >= 2
    for a in (0, 1):  # the seam between two tiles is no stronger than the texture's own steps
        seam = np.abs(np.take(img, 0, axis=a) - np.take(img, -1, axis=a)).mean()
        inner = np.abs(np.diff(img, axis=a)).mean(axis=(1 - a, 2)).max()
        assert seam <= inner + 1e-9, (kind, a, seam, inner)


def test_catalogue_is_independent_of_the_mujoco_world_and_hand_sized():
    assert len(CATALOGUE) >= 20 and not set(CATALOGUE) & set(MUJOCO_CATALOGUE)
    for name in [*NAMED, "blob_000", "blob_517", "blob_999"]:
        m = load_object(name)
        assert 0.02 < m.dims_m.max() <= 0.16, (name, m.dims_m)
        np.testing.assert_allclose(m.vertices_m[np.unique(m.faces)].min(0), -m.dims_m / 2, atol=1e-9)
    with pytest.raises(ConfigError, match="pybullet catalogue"):
        load_object("blob_1000")
    with pytest.raises(ConfigError, match="objects"):
        WorldConfig(targets=("baseball",))
    with pytest.raises(ConfigError, match="n_objects_max"):
        WorldConfig(n_objects_max=0)


SMALL = BulletSequenceConfig(width_px=160, height_px=120, world=WorldConfig(texture_px=64, structure_texture_px=128),
                             approach=ApproachConfig(start_distance_m=(0.35, 0.6), n_frames=(14, 18),
                                                     hold_frames=(2, 3)))


@pytest.fixture(scope="module")
def small_bullet_sequence(tmp_path_factory):
    return generate_sequence(SMALL, (5, 1), tmp_path_factory.mktemp("pyb") / "seq")


def test_sequence_contract(small_bullet_sequence):
    seq_dir = small_bullet_sequence
    seq = open_sequence(seq_dir)
    meta = json.loads((seq_dir / "meta.json").read_text())
    assert meta["generator"] == "byogg.sim.pybullet_world" and meta["renderer"] == "pybullet"
    assert meta["target"] in CATALOGUE and meta["target"] not in MUJOCO_CATALOGUE
    assert len(seq) == meta["n_frames"] and seq.has_depth and seq.intrinsics == HANNES_640x480.scaled(160, 120)
    np.testing.assert_allclose(seq.poses_gt[0], np.eye(4), atol=1e-9)
    objs = json.loads((seq_dir / "truth" / "objects.json").read_text())
    assert {"frame", "object_frame", "ids", "objects", "target_id", "grasp", "table"} <= set(objs)
    assert set(objs["grasp"]) == {"aim_point_m", "contact_point_m", "approach", "standoff_m", "camera_end_m"}
    assert {"id", "name", "category", "split", "ycb", "dims_m", "rest_pose", "is_target", "T_world_obj",
            "mass_kg"} <= set(objs["objects"][0])
    traj = json.loads((seq_dir / "truth" / "trajectory.json").read_text())
    assert len(traj["camera_to_contact_m"]) == len(seq)
    assert traj["camera_to_contact_m"][-1] == pytest.approx(objs["grasp"]["standoff_m"], abs=0.004)
    seg0 = cv2.imread(str(seq_dir / "truth" / "seg" / "000000.png"), cv2.IMREAD_UNCHANGED)
    assert seg0.dtype == np.uint16 and set(np.unique(seg0)) <= set(range(len(objs["objects"]) + 1)) and (seg0 == 1).any()
    # every object rests on the table top (its lowest vertex on the table plane, settled by the physics)
    T_w_table = np.asarray(objs["table"]["T_world_table"])
    for o in objs["objects"]:
        v = load_object(o["name"]).vertices_m
        T = inverse(T_w_table) @ np.asarray(o["T_world_obj"])
        assert abs((v @ T[:3, :3].T + T[:3, 3])[:, 2].min()) < 0.0006, o["name"]


def test_poses_depth_and_truth_agree(small_bullet_sequence):
    """The intended contact point is the surface the last frame sees near its centre; frame 0's target surface,
    moved by the poses, lands on the target's pixels and depth of a later frame."""
    seq = open_sequence(small_bullet_sequence)
    K = seq.intrinsics
    objs = json.loads((small_bullet_sequence / "truth" / "objects.json").read_text())
    n = len(seq)
    T_last = seq.poses_gt[n - 1]
    c_cam = inverse(T_last) @ np.r_[objs["grasp"]["contact_point_m"], 1.0]
    uv, _ = K.project(c_cam[None, :3])
    # on the optical axis but for the hand's tremor (up to 1 mm at 1-3 cm)
    assert np.hypot(uv[0, 0] - K.cx, uv[0, 1] - K.cy) < 0.1 * K.width_px
    d_last = read_depth_png(small_bullet_sequence / "depth" / f"{n - 1:06d}.png")
    u, v = np.round(uv[0]).astype(int)
    assert abs(d_last[v, u] - c_cam[2]) < 0.002
    seg0 = cv2.imread(str(small_bullet_sequence / "truth" / "seg" / "000000.png"), cv2.IMREAD_UNCHANGED)
    d0 = read_depth_png(small_bullet_sequence / "depth" / "000000.png")
    k = n // 2
    segk = cv2.imread(str(small_bullet_sequence / "truth" / "seg" / f"{k:06d}.png"), cv2.IMREAD_UNCHANGED)
    dk = read_depth_png(small_bullet_sequence / "depth" / f"{k:06d}.png")
    vv, uu = np.nonzero((seg0 == 1) & (d0 > 0))
    p0 = K.unproject(np.stack([uu, vv], 1).astype(float), d0[vv, uu])
    T_k_0 = inverse(seq.poses_gt[k]) @ seq.poses_gt[0]
    pk = p0 @ T_k_0[:3, :3].T + T_k_0[:3, 3]
    uvk, zk = K.project(pk)
    ik = np.round(uvk).astype(int)
    inside = (ik[:, 0] >= 0) & (ik[:, 0] < K.width_px) & (ik[:, 1] >= 0) & (ik[:, 1] < K.height_px)
    assert inside.mean() > 0.5
    ik, zk = ik[inside], zk[inside]
    on_target = segk[ik[:, 1], ik[:, 0]] == 1
    assert on_target.mean() > 0.8
    dz = np.abs(dk[ik[:, 1], ik[:, 0]] - zk)[on_target]
    assert np.median(dz) < 0.002


def test_same_seed_same_bytes(small_bullet_sequence, tmp_path):
    again = generate_sequence(SMALL, (5, 1), tmp_path / "again")
    files = sorted(p.relative_to(small_bullet_sequence) for p in small_bullet_sequence.rglob("*") if p.is_file())
    assert files == sorted(p.relative_to(again) for p in again.rglob("*") if p.is_file())
    for f in files:
        assert (small_bullet_sequence / f).read_bytes() == (again / f).read_bytes(), f


def test_camera_effects_change_only_rgb(small_bullet_sequence, tmp_path):
    cfg = replace(SMALL, camera_effects=camera_effects_preset("default"))
    fx = generate_sequence(cfg, (5, 1), tmp_path / "fx")
    meta = json.loads((fx / "meta.json").read_text())
    assert meta["camera_effects"]["preset"] == "default" and "exposure_s" in meta["camera_effects"]
    frames = json.loads((fx / "truth" / "camera.json").read_text())["frames"]
    assert len(frames) == meta["n_frames"] and max(f["subframes"] for f in frames) > 1  # motion blur rendered
    same = ["poses.txt", "intrinsics.txt", "truth/objects.json", "truth/trajectory.json"]
    same += [str(p.relative_to(fx)) for p in sorted(fx.glob("depth/*.png")) + sorted(fx.glob("truth/seg/*.png"))]
    for f in same:
        assert (fx / f).read_bytes() == (small_bullet_sequence / f).read_bytes(), f
    a = cv2.imread(str(fx / "rgb" / "000005.png")).astype(float)
    b = cv2.imread(str(small_bullet_sequence / "rgb" / "000005.png")).astype(float)
    assert np.abs(a - b).mean() > 1.0


def test_cli_renderer_pybullet(tmp_path, capsys):
    args = ["sequences", "--n", "1", "--seed", "3", "--out", str(tmp_path / "s"), "--size", "96", "72",
            "--workers", "1", "--no-progress"]
    r = CliRunner().invoke(synth, [*args, "--renderer", "pybullet", "--objects", "straight_mug,duck",
                                   "--max-objects", "2"])
    assert r.exit_code == 0, r.output + repr(r.exception)
    meta = json.loads((tmp_path / "s" / "seq_000000" / "meta.json").read_text())
    assert meta["renderer"] == "pybullet" and meta["target"] in ("straight_mug", "duck") and len(meta["objects"]) <= 2
    bad = ["synth", *args[:6], str(tmp_path / "bad"), *args[7:]]
    assert main([*bad, "--renderer", "pybullet", "--objects", "baseball"]) == 2
    assert "baseball" in capsys.readouterr().err and not (tmp_path / "bad").exists()
    assert main([*bad, "--renderer", "blender"]) == 2
    assert main([*bad, "--renderer", "pybullet", "--hand-in-view"]) == 2
    assert "MuJoCo world" in capsys.readouterr().err and not (tmp_path / "bad").exists()
