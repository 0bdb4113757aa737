"""``anchored`` after a loss: the motion prior in capture time, re-acquisition against the keyframe map,
candidates triangulated where D0 has no depth, and each frame's own depth (``frame_depth``)."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from byogg.geometry.se3 import make_T, rot_y, rot_z, se3_exp
from byogg.odometry import AnchoredConfig, AnchoredOdometry
from byogg.odometry.anchored.candidates import triangulate_midpoint
from byogg.odometry.anchored.motion import ConstantVelocity
from byogg.odometry.anchored.relocalise import _best_unique
from byogg.types import DepthMap, RgbFrame


def _run(vo, frames, depth0):
    out = [vo.start(frames[0], depth0)]
    stats = [vo.last_stats]
    for f in frames[1:]:
        out.append(vo.update(f))
        stats.append(vo.last_stats)
    return out, stats


def _err(results, poses):
    return np.array([np.linalg.norm(r.position_m - T[:3, 3]) for r, T in zip(results, poses, strict=True)])


def test_constant_velocity_extrapolates_in_time():
    cv = ConstantVelocity(max_gap_s=0.5)
    assert cv.predict(0.1) is None
    cv.reset(np.eye(4), 0.0)
    step = se3_exp([0.01, 0.0, 0.02, 0.0, 0.03, 0.0])
    cv.accept(step, 1 / 30)
    np.testing.assert_allclose(cv.predict(3 / 30), step @ step @ step, atol=1e-12)  # a dropped frame: two steps
    assert cv.predict(1 / 30 + 0.6) is None  # too far to extrapolate
    cv.accept(step, 1.0)  # long after the last pose: the velocity is forgotten
    assert cv.twist_per_s is None and cv.predict(1.03) is None


def test_triangulate_midpoint():
    X = np.array([[0.1, -0.05, 0.8], [0.0, 0.0, 2.0]])
    c_a, c_b = np.zeros((2, 3)), np.tile([0.05, 0.0, 0.0], (2, 1))
    d_a = X / np.linalg.norm(X, axis=1, keepdims=True)
    d_b = (X - c_b) / np.linalg.norm(X - c_b, axis=1, keepdims=True)
    Xt, s, t = triangulate_midpoint(c_a, d_a, c_b, d_b)
    np.testing.assert_allclose(Xt, X, atol=1e-12)
    assert (s > 0).all() and (t > 0).all()
    _, s, _ = triangulate_midpoint(c_a[:1], d_a[:1], c_a[:1], d_a[:1])
    assert np.isnan(s).all()  # parallel rays


def test_best_unique_ratio_test_across_points():
    # query 0: point 7 (10) well ahead of point 8 (40): kept; query 1: points 7 (12) and 9 (13): ambiguous;
    # query 2: point 8 through two keyframes' descriptors (20, 22): one point, not ambiguous; query 3: too far.
    q = np.array([0, 0, 1, 1, 2, 2, 3])
    pid = np.array([7, 8, 7, 9, 8, 8, 5])
    dist = np.array([10, 40, 12, 13, 20, 22, 90])
    bq, bp = _best_unique(q, pid, dist, 0.8)
    assert dict(zip(bq.tolist(), bp.tolist(), strict=True)) == {0: 7, 2: 8}  # 1 ambiguous, 3 too far


def _rolled(seq_factory, roll_deg: float):
    """Blank frames 6-9 while the camera turns ``roll_deg`` about its optical axis, then the turned view."""
    from byogg.sim.analytic import make_demo_scene, render_sequence

    K = seq_factory(320, seed=5, n_frames=2).intrinsics
    demo = make_demo_scene(np.random.default_rng(5))
    poses = [
        make_T(R=rot_z(np.deg2rad(roll_deg * min(max(0, k - 5) / 5, 1.0))), t=[0.001 * k, 0.0, 0.002 * k])
        for k in range(20)
    ]
    out = render_sequence(demo.scene, K, poses)
    frames = [
        RgbFrame(image_rgb_u8=np.full_like(rgb, 128) if 5 < k < 10 else rgb, intrinsics=K, timestamp_s=k / 30, index=k)
        for k, (rgb, _, _) in enumerate(out)
    ]
    return frames, poses, DepthMap.from_raw(out[0][1], K)


@pytest.mark.parametrize("roll_deg", [20.0, 45.0])
def test_reacquires_against_the_map_after_a_turn_in_a_gap(sequence_factory, roll_deg):
    """KLT cannot follow a turn about the optical axis made during blank frames; the keyframe map can."""
    frames, poses, depth0 = _rolled(sequence_factory, roll_deg)
    cfg = AnchoredConfig(reloc_min_inliers=15)  # 320x240: fewer points than the 640x480 defaults expect
    res, stats = _run(AnchoredOdometry(cfg), frames, depth0)
    assert all(not res[k].tracking_ok for k in range(6, 10))
    assert res[10].tracking_ok and stats[10].reason == "relocalised"
    assert all(r.tracking_ok for r in res[10:])
    err = _err(res, poses)
    assert err[10:].max() < 0.01
    # Without the map the odometer never gets back; it keeps the last good pose.
    off, off_stats = _run(AnchoredOdometry(AnchoredConfig(relocalise=False)), frames, depth0)
    assert not any(r.tracking_ok for r in off[6:])
    np.testing.assert_array_equal(off[-1].T_world_cam, off[5].T_world_cam)
    # Deterministic, relocalisation included.
    again, _ = _run(AnchoredOdometry(cfg), frames, depth0)
    for a, b in zip(res, again, strict=True):
        np.testing.assert_array_equal(a.T_world_cam, b.T_world_cam)


def _sideways(seq_factory):
    """The demo scene seen while the camera slides right and turns; D0 has depth only on the left third."""
    from byogg.sim.analytic import make_demo_scene, render_sequence

    seq = seq_factory(320, seed=11, n_frames=2)
    demo = make_demo_scene(np.random.default_rng(11))
    T0 = np.eye(4)
    poses = [T0 @ make_T(R=rot_y(np.deg2rad(-0.4 * k)), t=[0.01 * k, 0.0, 0.0]) for k in range(40)]
    out = render_sequence(demo.scene, seq.intrinsics, poses)
    K = seq.intrinsics
    frames = [RgbFrame(image_rgb_u8=rgb, intrinsics=K, timestamp_s=k / 30, index=k, depth_sensor_m=d)
              for k, (rgb, d, _) in enumerate(out)]
    d0 = out[0][1].copy()
    d0[:, K.width_px // 3 :] = 0.0
    return frames, poses, DepthMap.from_raw(d0, K)


def test_candidates_triangulate_where_d0_has_no_depth(sequence_factory):
    """The camera slides past the part of the wall D0 covers: triangulated candidates carry the pose on."""
    frames, poses, depth0 = _sideways(sequence_factory)
    res, stats = _run(AnchoredOdometry(), frames, depth0)
    assert all(r.tracking_ok for r in res)
    assert sum(s.n_promoted for s in stats) >= 100 and stats[-1].n_inliers >= 100
    err = _err(res, poses)
    assert float(np.sqrt(np.mean(err**2))) < 0.003 and err[-1] < 0.005
    # Only points on D0: tracking ends once D0's part of the wall has left the view.
    d0_only, _ = _run(AnchoredOdometry(AnchoredConfig(max_candidates=0)), frames, depth0)
    assert not d0_only[-1].tracking_ok


def test_frame_depth_anchors_on_each_frames_depth(sequence_factory):
    frames, poses, depth0 = _sideways(sequence_factory)
    res, stats = _run(AnchoredOdometry(AnchoredConfig(frame_depth=True)), frames, depth0)
    assert all(r.tracking_ok for r in res)
    assert stats[-1].n_candidates == 0  # every new corner had a depth
    # The measured depths also enter the pose solve: well under the 0.4 mm of anchoring alone here.
    assert float(np.sqrt(np.mean(_err(res, poses) ** 2))) < 0.00015
    # Off by default: the same frames (which carry depth) tracked monocularly give other poses.
    mono, _ = _run(AnchoredOdometry(), frames, depth0)
    assert not np.allclose(mono[-1].T_world_cam, res[-1].T_world_cam)


def test_reobserve_finds_the_keyframes_points_again(seq_qvga):
    """Points of F0 are tracked again from F0's image into a later frame, at the pixels the true pose gives."""
    import cv2

    from byogg.odometry.anchored.relocalise import KeyframeMap

    K = seq_qvga.intrinsics
    vo = AnchoredOdometry()
    vo.start(seq_qvga.frames[0], seq_qvga.depth0)
    kmap: KeyframeMap = vo._map
    assert len(kmap.keyframes) == 1 and kmap.keyframes[0].index == 0
    k = 6
    T = seq_qvga.poses[k]
    gray = cv2.cvtColor(seq_qvga.frames[k].image_rgb_u8, cv2.COLOR_RGB2GRAY)
    uv, ids = kmap.reobserve(gray, T @ make_T(t=[0.002, -0.001, 0.0]), K, np.zeros(0, np.int64))  # 2 mm off
    assert len(ids) >= 0.5 * len(kmap.keyframes[0].ids)
    X = kmap.points(ids)
    true_uv, _ = K.project((X - T[:3, 3]) @ T[:3, :3])
    assert np.median(np.linalg.norm(uv - true_uv, axis=1)) < 0.3
    # Points already tracked are not returned again.
    uv2, ids2 = kmap.reobserve(gray, T, K, ids[: len(ids) // 2])
    assert not np.isin(ids2, ids[: len(ids) // 2]).any() and len(ids2) >= len(ids) // 3


def test_refine_with_prior_data_decide_when_many_prior_when_few():
    from byogg.geometry.camera import Intrinsics
    from byogg.odometry.anchored.pose import project, refine_with_prior

    K = Intrinsics(fx=600.0, fy=600.0, cx=319.5, cy=239.5, width_px=640, height_px=480)
    X = np.random.default_rng(0).uniform([-0.2, -0.15, 0.4], [0.2, 0.15, 0.8], (50, 3))
    T_true = se3_exp([0.01, -0.005, 0.02, 0.01, -0.02, 0.005])
    uv = project(T_true, X, K)
    np.testing.assert_allclose(refine_with_prior(X, uv, np.eye(4), 1.0, 1.0, K), T_true, atol=1e-6)
    # Two points cannot fix six degrees of freedom: the prior holds the rest.
    T = refine_with_prior(X[:2], uv[:2], np.eye(4), 1e-4, 1e-4, K)
    assert np.abs(T - np.eye(4)).max() < 1e-3


def test_few_points_are_tracked_with_the_motion_prior(seq_qvga):
    """Fewer points than PnP-RANSAC is given (min_inliers 150 here stands for a plain view): the pose
    from them and the constant-velocity prior carries on; without the prior those frames are lost."""
    cfg = AnchoredConfig(min_inliers=150, keyframe_min_tracks=200)
    res, stats = _run(AnchoredOdometry(cfg), seq_qvga.frames, seq_qvga.depth0)
    assert all(r.tracking_ok for r in res)
    assert sum(s.reason == "ok_prior" for s in stats) >= 8
    assert _err(res, seq_qvga.poses).max() < 0.002
    off, _ = _run(AnchoredOdometry(replace(cfg, prior_min_inliers=0)), seq_qvga.frames, seq_qvga.depth0)
    assert sum(not r.tracking_ok for r in off) >= 8


def test_a_long_loss_tries_the_map_every_third_frame(seq_qvga, monkeypatch):
    """Each of the first five lost frames tries the map, then every third (a plain view can last seconds)."""
    from byogg.odometry.anchored.relocalise import KeyframeMap

    calls = []
    real = KeyframeMap.relocalise
    monkeypatch.setattr(KeyframeMap, "relocalise", lambda self, gray, K: calls.append(1) or real(self, gray, K))
    K = seq_qvga.intrinsics
    vo = AnchoredOdometry()
    vo.start(seq_qvga.frames[0], seq_qvga.depth0)
    for k in range(1, 13):  # 12 blank frames: lost 1..12 frames
        vo.update(RgbFrame(image_rgb_u8=np.full((240, 320, 3), 128, np.uint8), intrinsics=K, timestamp_s=k / 30, index=k))
    assert len(calls) == 5 + 3  # lost 1-5, then 6, 9, 12


def test_icp_point_to_plane_recovers_a_small_motion():
    from byogg.geometry.camera import Intrinsics
    from byogg.odometry.anchored.icp import DepthGrid, icp_point_to_plane

    K = Intrinsics(fx=300.0, fy=300.0, cx=159.5, cy=119.5, width_px=320, height_px=240)
    v, u = np.mgrid[0:240, 0:320].astype(np.float64)
    # A floor tilted away and two boxes in front of it whose faces turn left and up: three plane
    # orientations, so no motion slides along all of them.
    depth = 1.0 / (1.0 / 0.8 + 0.6 * (v - 120) / 300.0 / 0.8)
    box = (u > 40) & (u < 140) & (v > 60) & (v < 160)
    depth[box] = 0.5 + 0.002 * (u[box] - 40)
    box2 = (u > 180) & (u < 290) & (v > 40) & (v < 150)
    depth[box2] = 0.6 + 0.002 * (v[box2] - 40)
    target = DepthGrid.from_depth(depth.astype(np.float32), K, 2, 0.05, 5.0)
    T_true = se3_exp([0.006, -0.004, 0.01, 0.01, -0.008, 0.012])  # T_tgt_src
    src = (target.points() - T_true[:3, 3]) @ T_true[:3, :3]  # seen from the moved camera: R^T (p_tgt - t)
    T, n, rmse = icp_point_to_plane(src, target, K, np.eye(4), max_dist_m=0.05, iterations=30)
    assert n > 0.8 * len(src) and rmse < 1e-3
    np.testing.assert_allclose(T[:3, 3], T_true[:3, 3], atol=5e-4)
    np.testing.assert_allclose(T[:3, :3], T_true[:3, :3], atol=2e-3)


def test_frame_depth_tracks_through_blank_images_by_icp(sequence_factory):
    """Frames with no image texture but with depth: ICP of the depth on the last good frame's holds the pose."""
    frames, poses, depth0 = _sideways(sequence_factory)
    blank = range(10, 16)
    frames = [
        replace(f, image_rgb_u8=np.full_like(f.image_rgb_u8, 128)) if k in blank else f for k, f in enumerate(frames)
    ]
    res, stats = _run(AnchoredOdometry(AnchoredConfig(frame_depth=True)), frames, depth0)
    assert all(r.tracking_ok for r in res)
    assert all(stats[k].reason == "ok_depth" for k in blank)
    assert _err(res, poses).max() < 0.01  # about a millimetre per blank frame here
    off, _ = _run(AnchoredOdometry(AnchoredConfig(frame_depth=True, icp_step_px=0)), frames, depth0)
    assert not any(off[k].tracking_ok for k in blank)
