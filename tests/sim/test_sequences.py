"""Approach sequences: the contract, geometric consistency of depth and poses, masks, determinism, resume."""

from __future__ import annotations

import hashlib
import json
from dataclasses import replace
from pathlib import Path

import cv2
import numpy as np
import pytest

import byogg.sim.sequences as S
from byogg.errors import ConfigError
from byogg.geometry.se3 import make_T, so3_exp
from byogg.io.sequence import open_sequence
from byogg.sim.approach import ApproachConfig
from byogg.sim.objects import make_object
from byogg.sim.sequences import SequenceConfig, generate_sequence, generate_sequences, resolve_intrinsics

pytest.importorskip("mujoco")


def _seg(seq, k: int) -> np.ndarray:
    return cv2.imread(str(seq.root / "truth" / "seg" / f"{k:06d}.png"), cv2.IMREAD_UNCHANGED)


def _reprojection_errors(seq, k: int, T_world_cam_k: np.ndarray) -> np.ndarray:
    """|depth of frame k moved into frame 0 - depth of frame 0| where both see the same object (or background)."""
    K = seq.intrinsics
    d0 = seq.frame(0).depth_sensor_m
    dk = seq.frame(k).depth_sensor_m
    s0, sk = _seg(seq, 0), _seg(seq, k)
    valid = dk > 0
    pts = K.unproject_depth(dk)[valid]
    lab = sk[valid]
    pw = pts @ T_world_cam_k[:3, :3].T + T_world_cam_k[:3, 3]  # world = camera of frame 0
    uv, z = K.project(pw)
    u = np.round(uv[:, 0])
    v = np.round(uv[:, 1])
    ok = (z > 0) & (u >= 0) & (u < K.width_px) & (v >= 0) & (v < K.height_px)
    u, v, z, lab = u[ok].astype(int), v[ok].astype(int), z[ok], lab[ok]
    same = (d0[v, u] > 0) & (s0[v, u] == lab)
    return np.abs(d0[v, u][same] - z[same])


def test_contract_and_pose0(small_sequence, small_seq_cfg):
    seq = open_sequence(small_sequence)
    n = len(seq)
    lo, hi = small_seq_cfg.approach.n_frames
    assert lo <= n <= hi and seq.has_depth and seq.poses_gt is not None and len(seq.poses_gt) == n
    assert seq.intrinsics.size_wh == (320, 240)
    np.testing.assert_allclose(seq.poses_gt[0], np.eye(4), atol=1e-9)  # world = camera of frame 0
    assert seq.fps == 30.0
    f = seq.frame(n - 1)
    assert f.image_rgb_u8.shape == (240, 320, 3)
    seg = _seg(seq, n - 1)
    assert seg.dtype == np.uint16 and seg.shape == (240, 320)
    assert len(list((seq.root / "truth" / "seg").glob("*.png"))) == n


def test_depth_moves_onto_frame0_with_true_poses(small_sequence):
    """Frame k's depth, moved into frame 0 with the ground-truth poses, lands on frame 0's depth."""
    seq = open_sequence(small_sequence)
    n = len(seq)
    checked = 0
    for k in (n // 4, n // 2, 3 * n // 4):
        err = _reprojection_errors(seq, k, seq.poses_gt[k])
        if len(err) < 500:  # frame k sees too little of frame 0's surfaces
            continue
        assert np.median(err) <= 0.005, (k, np.median(err))
        checked += 1
    assert checked >= 2
    # the check has teeth: a pose 1 cm off along the optical axis does not pass
    k = n // 4
    T_bad = seq.poses_gt[k] @ make_T(so3_exp([0.0, np.deg2rad(0.5), 0.0]), [0.0, 0.0, 0.01])
    assert np.median(_reprojection_errors(seq, k, T_bad)) > 0.005


def test_masks_match_depth_discontinuities(small_sequence):
    seq = open_sequence(small_sequence)
    for k in (0, len(seq) // 2):
        d = seq.frame(k).depth_sensor_m
        s = _seg(seq, k).astype(np.int32)
        assert (s == 1).any()  # the target is in view
        for axis in (0, 1):
            d1, d2 = (d[:-1], d[1:]) if axis == 0 else (d[:, :-1], d[:, 1:])
            s1, s2 = (s[:-1], s[1:]) if axis == 0 else (s[:, :-1], s[:, 1:])
            both = (d1 > 0) & (d2 > 0)
            # (1) at a big depth jump whose near side is an object, the far side carries another label:
            #     masks do not bleed over an occluding contour
            near_is_obj = np.where(d1 < d2, s1, s2) > 0
            jump = both & (np.abs(d1 - d2) > 0.03) & near_is_obj
            assert jump.sum() > 20
            assert (s1[jump] != s2[jump]).mean() > 0.97
            # (2) across an object/background boundary the object is in front (or touching: its contact line)
            bound = both & (s1 != s2) & ((s1 == 0) | (s2 == 0))
            d_obj = np.where(s1 > 0, d1, d2)[bound]
            d_bg = np.where(s1 > 0, d2, d1)[bound]
            assert bound.sum() > 20
            assert (d_obj <= d_bg + 0.005).mean() > 0.97


def test_ground_truth_files(small_sequence, small_seq_cfg):
    seq = open_sequence(small_sequence)
    K = seq.intrinsics
    truth = json.loads((small_sequence / "truth" / "objects.json").read_text())
    traj = json.loads((small_sequence / "truth" / "trajectory.json").read_text())
    meta = json.loads((small_sequence / "meta.json").read_text())
    objs = {o["id"]: o for o in truth["objects"]}
    assert truth["target_id"] == 1 and objs[1]["is_target"] and objs[1]["name"] == meta["target"]
    assert objs[1]["name"] in small_seq_cfg.scene.targets
    s0 = _seg(seq, 0)
    assert set(np.unique(s0)) <= {0} | set(objs)
    # object poses agree with the masks: the projected model of the target covers its mask in frame 0

    T = np.array(objs[1]["T_world_obj"])
    v = make_object(objs[1]["name"]).vertices_m @ T[:3, :3].T + T[:3, 3]
    uv, z = K.project(v)
    mask = s0 == 1
    vv, uu = np.nonzero(mask)
    # the target is roughly centred in the first frame
    assert abs(uu.mean() - K.cx) < 0.25 * K.width_px and abs(vv.mean() - K.cy) < 0.25 * K.height_px
    assert abs(np.nanmean(uv[:, 0]) - uu.mean()) < 0.25 * (uu.max() - uu.min() + 1) + 3
    inside = (uv[:, 0] >= uu.min() - 3) & (uv[:, 0] <= uu.max() + 3)
    assert inside.mean() > 0.9
    # the approach: starts 0.35-0.7 m away, ends 1-3 cm from the contact point, along the optical axis
    d = np.array(traj["camera_to_contact_m"])
    assert 0.3 <= np.array(traj["camera_to_aim_m"])[0] <= 0.75
    assert 0.008 <= d[-1] <= 0.033
    g = truth["grasp"]
    np.testing.assert_allclose(seq.poses_gt[-1][:3, 3], g["camera_end_m"], atol=0.004)
    assert seq.poses_gt[-1][:3, 2] @ np.array(g["approach"]) > np.cos(np.deg2rad(3))
    # the last frame looks at the target's surface from the standoff distance
    dl = seq.frame(len(seq) - 1).depth_sensor_m
    h, w = dl.shape
    assert _seg(seq, len(seq) - 1)[h // 2, w // 2] == 1
    assert dl[h // 2, w // 2] == pytest.approx(g["standoff_m"], abs=0.004)
    # distances shrink overall and the end is slow (the trigger gets frames)
    assert d[-1] < 0.1 * d[0]
    assert traj["hold"][-1] and not traj["hold"][0]


def _digest(folder: Path) -> dict[str, str]:
    return {str(p.relative_to(folder)): hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(folder.rglob("*")) if p.is_file()}


@pytest.fixture(scope="module")
def tiny_cfg(small_seq_cfg):
    return replace(small_seq_cfg, width_px=160, height_px=120, approach=ApproachConfig(n_frames=(8, 10), hold_frames=(1, 2)))


def test_same_seed_same_files(tmp_path, tiny_cfg):
    a = generate_sequence(tiny_cfg, (3, 1), tmp_path / "a")
    b = generate_sequence(tiny_cfg, (3, 1), tmp_path / "b")
    c = generate_sequence(tiny_cfg, (3, 2), tmp_path / "c")
    da, db = _digest(a), _digest(b)
    assert da == db and len(da) > 20
    assert _digest(c) != da


def test_resume_skips_existing(tmp_path, tiny_cfg, monkeypatch):
    paths = S.generate_sequences(2, 5, tmp_path, tiny_cfg, workers=1, progress=False)
    assert [p.name for p in paths] == ["seq_000000", "seq_000001"] and all(p.is_dir() for p in paths)
    before = {p: p.joinpath("meta.json").stat().st_mtime_ns for p in paths}
    calls = []
    real = S.generate_sequence
    monkeypatch.setattr(S, "generate_sequence", lambda *a, **k: calls.append(a[1]) or real(*a, **k))
    paths2 = S.generate_sequences(3, 5, tmp_path, tiny_cfg, workers=1, progress=False)
    assert calls == [(5, 2)]  # only the missing sequence is made
    assert {p: p.joinpath("meta.json").stat().st_mtime_ns for p in paths2[:2]} == before
    assert not list(tmp_path.glob("*.partial"))


def test_bad_config():
    with pytest.raises(ConfigError, match="camera"):
        resolve_intrinsics("gopro")
    with pytest.raises(ConfigError, match="width_px"):
        SequenceConfig(width_px=320)
    K = resolve_intrinsics("hannes", 320, 240)
    assert K.size_wh == (320, 240) and K.fx == pytest.approx(609.6371 / 2)


@pytest.mark.slow
def test_default_config_640x480(tmp_path):
    """The default sequence (Hannes 640x480, 45-90 frames): pose 0 = I, depth consistent with the poses."""

    cfg = SequenceConfig()
    seq = open_sequence(generate_sequence(cfg, 0, tmp_path / "seq"))
    n = len(seq)
    assert 45 <= n <= 90 and seq.intrinsics == cfg.intrinsics()
    np.testing.assert_allclose(seq.poses_gt[0], np.eye(4), atol=1e-9)
    meds = [np.median(_reprojection_errors(seq, k, seq.poses_gt[k])) for k in (n // 3, 2 * n // 3)]
    assert max(meds) <= 0.005, meds
    traj = json.loads((seq.root / "truth" / "trajectory.json").read_text())
    assert 0.35 - 0.005 <= traj["camera_to_aim_m"][0] <= 0.7 + 0.005
    assert 0.008 <= traj["camera_to_contact_m"][-1] <= 0.033


@pytest.mark.slow
def test_parallel_equals_serial(tmp_path, tiny_cfg):
    """Two worker processes give the same bytes as one process (seeds do not depend on scheduling)."""

    a = generate_sequences(2, 9, tmp_path / "a", tiny_cfg, workers=2, progress=False)
    b = generate_sequences(2, 9, tmp_path / "b", tiny_cfg, workers=1, progress=False)
    for pa, pb in zip(a, b, strict=True):
        assert _digest(pa) == _digest(pb)
