"""byogg.io.datasets: tiny fake TUM RGB-D, 7-Scenes and TUM-pair folders in the datasets' own layouts."""

import json

import cv2
import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from byogg.errors import InputError
from byogg.geometry.se3 import make_T
from byogg.io.datasets import convert_7scenes, convert_tum_pairs, convert_tum_rgbd
from byogg.io.datasets.tum_rgbd import associate, interpolate_poses
from byogg.io.images import read_depth_png
from byogg.io.sequence import open_sequence

W, H = 640, 480
T0 = 1305031102.0


def pose_at(t):
    """The fake camera's motion: constant velocity and constant angular velocity about a fixed axis."""
    dt = t - T0
    R = Rotation.from_rotvec(np.array([0.1, 0.3, -0.2]) * dt).as_matrix() @ Rotation.from_rotvec([0.3, 0.2, 0.1]).as_matrix()
    return make_T(R, np.array([1.0, 2.0, 1.5]) + np.array([0.2, -0.1, 0.05]) * dt)


def _img(k):
    y, x = np.mgrid[0:H, 0:W]
    return np.stack([(x + 7 * k) % 256, (y * 2) % 256, np.full_like(x, 40 * k % 256)], -1).astype(np.uint8)


@pytest.fixture
def tum_dir(tmp_path):
    """6 colour frames at ~30 Hz, depth 5 ms later (frame 3 has none), mocap at 100 Hz from t0 + 0.02 s."""
    root = tmp_path / "rgbd_dataset_freiburg1_fake"
    (root / "rgb").mkdir(parents=True)
    (root / "depth").mkdir()
    rgb_t = np.round(T0 + np.arange(6) / 30.0, 6)  # as the list files write them
    rgb_lines, dep_lines = ["# color images", "# timestamp filename"], ["# depth maps"]
    for k, t in enumerate(rgb_t):
        cv2.imwrite(str(root / "rgb" / f"{t:.6f}.png"), cv2.cvtColor(_img(k), cv2.COLOR_RGB2BGR))
        rgb_lines.append(f"{t:.6f} rgb/{t:.6f}.png")
        if k == 3:
            continue
        td = t + 0.005
        raw = np.full((H, W), 5000 + 5 * k, np.uint16)  # 1.000 m + k mm
        raw[:10, :10] = 0  # no value
        raw[20, 20] = 5003  # 1000.6 mm -> 1001
        cv2.imwrite(str(root / "depth" / f"{td:.6f}.png"), raw)
        dep_lines.append(f"{td:.6f} depth/{td:.6f}.png")
    (root / "rgb.txt").write_text("\n".join(rgb_lines) + "\n")
    (root / "depth.txt").write_text("\n".join(dep_lines) + "\n")
    gt_lines = ["# ground truth trajectory", "# timestamp tx ty tz qx qy qz qw"]
    for t in T0 + 0.02 + np.arange(25) / 100.0:
        T = pose_at(t)
        q = Rotation.from_matrix(T[:3, :3]).as_quat()
        gt_lines.append(f"{t:.4f} " + " ".join(f"{v:.9f}" for v in [*T[:3, 3], *q]))
    (root / "groundtruth.txt").write_text("\n".join(gt_lines) + "\n")
    return root, rgb_t


def test_tum_rgbd_association_poses_depth_and_meta(tum_dir, tmp_path):
    root, rgb_t = tum_dir
    out = tmp_path / "seq"
    meta = convert_tum_rgbd(root, out)
    # frame 0 is before the ground truth (dropped), frame 3 has no depth: frames 1, 2, 4, 5 remain
    kept = [1, 2, 4, 5]
    assert meta["frames"] == {"rgb": 6, "associated_with_depth": 5, "with_ground_truth": 4, "written": 4, "start": 0}
    seq = open_sequence(out)
    assert len(seq) == 4 and seq.has_depth
    np.testing.assert_allclose(seq.timestamps_s, rgb_t[kept] - rgb_t[kept[0]], atol=1e-9)
    assert (seq.intrinsics.fx, seq.intrinsics.cx, seq.intrinsics.cy) == (525.0, 319.5, 239.5)
    # poses: the motion at the colour frames' times, in the first kept frame's camera
    want = [np.linalg.inv(pose_at(rgb_t[kept[0]])) @ pose_at(rgb_t[k]) for k in kept]
    np.testing.assert_allclose(seq.poses_gt, np.stack(want), atol=2e-6)
    np.testing.assert_allclose(seq.poses_gt[0], np.eye(4), atol=1e-9)
    # depth: value / 5 mm, 0 stays 0; frame i's depth is the one associated with it (1000 + k mm)
    for i, k in enumerate(kept):
        d = read_depth_png(out / "depth" / f"{i:06d}.png")
        assert d[100, 100] == pytest.approx((1000 + k) / 1000) and d[0, 0] == 0
    assert read_depth_png(out / "depth" / "000000.png")[20, 20] == pytest.approx(1.001)
    # colour copied byte for byte
    assert (out / "rgb" / "000000.png").read_bytes() == (root / "rgb" / f"{rgb_t[1]:.6f}.png").read_bytes()
    m = json.loads((out / "meta.json").read_text())
    assert m["fps"] == 30.0 and "CC BY 4.0" in m["source"]["licence"] and m["source"]["dataset"] == "TUM RGB-D"
    assert m["source"]["first_timestamp_s"] == pytest.approx(rgb_t[1])


def test_tum_rgbd_calibrated_camera_undistorts(tum_dir, tmp_path):
    root, _ = tum_dir
    meta = convert_tum_rgbd(root, tmp_path / "fr1", camera="auto", max_frames=2)
    assert meta["camera"] == "fr1" and meta["undistorted"]
    seq = open_sequence(tmp_path / "fr1")
    assert len(seq) == 2 and seq.intrinsics.fx == pytest.approx(517.306408)
    rgb, depth = seq.read(0)
    # the undistortion moves pixels: the image is not the source's, and depth keeps only source values or 0
    assert not np.array_equal(rgb, _img(1))
    assert set(np.unique(np.round(depth * 1000)).astype(int)) <= {0, 1001, 1005}


def test_associate_is_greedy_nearest_first():
    # one depth at 0.009 s: the colour frame at 0.010 (1 ms) takes it, not the earlier one at 0.000 (9 ms)
    assert associate(np.array([0.0, 0.01]), np.array([0.009]), 0.02) == [(1, 0)]
    # each index once, pairs sorted by the first index, nothing beyond the tolerance
    assert associate(np.array([0.0, 0.03, 0.5]), np.array([0.012, 0.028, 0.2]), 0.02) == [(0, 0), (1, 1)]


def test_interpolation_refuses_gaps_and_the_outside():
    t_gt = np.array([0.0, 0.01, 0.2, 0.21])
    T_gt = np.stack([pose_at(T0 + t) for t in t_gt])
    _, ok = interpolate_poses(t_gt, T_gt, np.array([-0.01, 0.005, 0.1, 0.205, 0.3]), 0.05)
    assert ok.tolist() == [False, True, False, True, False]


def test_tum_rgbd_bad_input_writes_nothing(tum_dir, tmp_path):
    root, _ = tum_dir
    (root / "groundtruth.txt").write_text("1305031102.1 1 2 3\n")
    with pytest.raises(InputError, match=r"groundtruth.txt:1: expected a timestamp and 7 fields"):
        convert_tum_rgbd(root, tmp_path / "x")
    assert not (tmp_path / "x").exists()
    (root / "groundtruth.txt").unlink()
    with pytest.raises(InputError, match="groundtruth.txt: not found"):
        convert_tum_rgbd(root, tmp_path / "x")
    (root / "groundtruth.txt").write_text(f"{T0 + 100:.4f} 0 0 0 0 0 0 1\n{T0 + 101:.4f} 0 0 0 0 0 0 1\n")
    with pytest.raises(InputError, match="no colour frame has both"):
        convert_tum_rgbd(root, tmp_path / "x")
    assert not any(p.name.startswith(".x") or p.name == "x" for p in tmp_path.iterdir())


def _seven_scenes(folder, n=4, ext="png", shift=0.0):
    folder.mkdir(parents=True)
    poses = []
    for k in range(n):
        stem = folder / f"frame-{k:06d}"
        cv2.imwrite(f"{stem}.color.{ext}", cv2.cvtColor(_img(k), cv2.COLOR_RGB2BGR))
        d = np.full((H, W), 1200 + k, np.uint16)
        d[:5] = 65535
        d[5:8] = 0
        cv2.imwrite(f"{stem}.depth.png", d)
        T = pose_at(T0 + k / 30.0 + shift)
        np.savetxt(f"{stem}.pose.txt", T)
        poses.append(T)
    return np.stack(poses)


def test_7scenes_scene_and_flat_layouts(tmp_path):
    scene = tmp_path / "redkitchen"
    p1 = _seven_scenes(scene / "seq-01")
    _seven_scenes(scene / "seq-02", n=3, shift=1.0)
    written = convert_7scenes(scene, tmp_path / "out")
    assert [p.name for p in written] == ["seq-01", "seq-02"]
    seq = open_sequence(tmp_path / "out" / "seq-01")
    assert len(seq) == 4 and seq.fps == 30.0 and (seq.intrinsics.fx, seq.intrinsics.cx) == (585.0, 320.0)
    np.testing.assert_allclose(seq.poses_gt, np.einsum("ij,njk->nik", np.linalg.inv(p1[0]), p1), atol=2e-6)
    d = read_depth_png(tmp_path / "out" / "seq-01" / "depth" / "000002.png")
    assert d[0, 0] == 0 and d[6, 0] == 0 and d[100, 100] == pytest.approx(1.202)  # 65535 -> 0, mm kept
    meta = json.loads((tmp_path / "out" / "seq-01" / "meta.json").read_text())
    assert "not registered" in meta["assumptions"]["registration"] and "Microsoft" in meta["source"]["licence"]
    # the tsdf-fusion copy: frames in one folder, jpg colour, camera-intrinsics.txt beside them
    flat = tmp_path / "tsdf"
    _seven_scenes(flat, n=3, ext="jpg")
    np.savetxt(flat / "camera-intrinsics.txt", np.array([[580.0, 0, 321.0], [0, 581.0, 239.0], [0, 0, 1]]))
    convert_7scenes(flat, tmp_path / "flat_out", start=1)
    seq = open_sequence(tmp_path / "flat_out")
    assert len(seq) == 2 and (seq.intrinsics.fx, seq.intrinsics.fy, seq.intrinsics.cx) == (580.0, 581.0, 321.0)
    assert (tmp_path / "flat_out" / "rgb" / "000000.jpg").read_bytes() == (flat / "frame-000001.color.jpg").read_bytes()


def test_7scenes_missing_pose_names_the_file(tmp_path):
    _seven_scenes(tmp_path / "s")
    (tmp_path / "s" / "frame-000002.pose.txt").unlink()
    with pytest.raises(InputError, match=r"frame-000002\.pose\.txt: missing"):
        convert_7scenes(tmp_path / "s", tmp_path / "o")
    assert not (tmp_path / "o").exists()


def test_tum_pairs(tmp_path):
    src = tmp_path / "pairs"
    (src / "case_1").mkdir(parents=True)
    (src / "kinect_params.txt").write_text("525\t0\t319.5\n0\t525\t239.5\n0\t0\t1")
    Ts = [pose_at(T0), pose_at(T0 + 0.1)]
    for tag, T, k in (("prev", Ts[0], 0), ("curr", Ts[1], 1)):
        cv2.imwrite(str(src / "case_1" / f"img_{tag}.png"), cv2.cvtColor(_img(k), cv2.COLOR_RGB2BGR))
        cv2.imwrite(str(src / "case_1" / f"dep_{tag}.png"), np.full((H, W), 7500, np.uint16))
        q = Rotation.from_matrix(T[:3, :3]).as_quat()
        (src / "case_1" / f"pose_{tag}.txt").write_text(" ".join(f"{v:.6f}" for v in [*T[:3, 3], *q]))
    (written,) = convert_tum_pairs(src, tmp_path / "out")
    seq = open_sequence(written)
    assert len(seq) == 2 and seq.intrinsics.fx == 525.0
    np.testing.assert_allclose(seq.poses_gt[1], np.linalg.inv(Ts[0]) @ Ts[1], atol=1e-5)
    assert seq.read(1)[1][50, 50] == pytest.approx(1.5)
    (src / "case_1" / "pose_curr.txt").write_text("1 2 3")
    with pytest.raises(InputError, match="pose_curr.txt: expected 7 finite numbers"):
        convert_tum_pairs(src, tmp_path / "out2")
