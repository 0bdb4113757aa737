"""Tests of the ``anchored`` odometry (KLT + PnP on points anchored to D0) on rendered approaches."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from byogg.errors import ConfigError, InputError, ShapeError
from byogg.geometry.camera import Intrinsics
from byogg.odometry import ODOMETRY, AnchoredConfig, AnchoredOdometry, Odometry
from byogg.odometry.anchored.keyframes import anchor_on_d0
from byogg.odometry.anchored.pose import tolerance_px
from byogg.odometry.anchored.surface import D0Surface, usable_depth
from byogg.odometry.anchored.tracking import detect_corners
from byogg.types import DepthMap, OdometryResult, RgbFrame


def run(vo: AnchoredOdometry, seq, frames=None) -> tuple[list[OdometryResult], list]:
    frames = seq.frames if frames is None else frames
    results = [vo.start(frames[0], seq.depth0)]
    stats = [vo.last_stats]
    for f in frames[1:]:
        results.append(vo.update(f))
        stats.append(vo.last_stats)
    return results, stats


def position_errors(results, poses) -> np.ndarray:
    return np.array([np.linalg.norm(r.position_m - T[:3, 3]) for r, T in zip(results, poses, strict=True)])


def test_registry_and_protocol():
    assert "anchored" in ODOMETRY.names()
    vo = ODOMETRY.create("anchored")
    assert isinstance(vo, AnchoredOdometry) and isinstance(vo, Odometry)
    assert ODOMETRY.get_config_cls("anchored") is AnchoredConfig
    vo2 = ODOMETRY.create("anchored", max_features=200)
    assert vo2.config.max_features == 200
    with pytest.raises(ConfigError, match="fb_max_px"):
        ODOMETRY.create("anchored", fb_max_px=-1.0)


@pytest.mark.parametrize(
    ("field", "value"),
    [
        ("max_features", 0),
        ("window_px", 20),
        ("pyramid_levels", -1),
        ("min_inliers", 3),
        ("ransac_confidence", 1.0),
        ("keyframe_min_fraction", 1.5),
        ("max_depth_m", 0.001),
        ("search_depth_factor", 1.0),
        ("max_rmse_px", float("nan")),
        ("min_inlier_fraction", 1.0),
        ("point_sigma_m", -1e-4),
        ("klt_min_eig", 0.0),
        ("grid_cells", (4, 0)),
        ("grid_cells", 4),
        ("detect_downsample", 0),
        ("surface_check_px", -1),
        ("surface_depth_span", 0.0),
        ("guided_pyramid_levels", 7),
        ("min_isotropy", 1.0),
        ("min_isotropy", -0.1),
        ("keyframe_min_interval", 0),
        ("reloc_levels", 0),
        ("max_candidates", -1),
        ("reobserve_levels", -2),
        ("reloc_ratio", 0.0),
        ("motion_max_gap_s", 0.0),
        ("map_keyframes", 0),
        ("reloc_min_inliers", 5),
        ("min_parallax_deg", 0.0),
    ],
)
def test_config_validation(field, value):
    with pytest.raises(ConfigError, match=field):
        AnchoredConfig(**{field: value})


def test_start_identity_and_errors(seq_qvga):
    vo = AnchoredOdometry()
    with pytest.raises(InputError, match="start"):
        vo.update(seq_qvga.frames[1])
    r0 = vo.start(seq_qvga.frames[0], seq_qvga.depth0)
    np.testing.assert_array_equal(r0.T_world_cam, np.eye(4))
    assert r0.tracking_ok and r0.n_tracked >= 100 and r0.index == 0
    # Anchored points are on D0: their depth is F0's depth at their pixels.
    assert vo.last_stats.n_from_f0 == r0.n_tracked
    small = seq_qvga.intrinsics.scaled(160, 120)
    other = RgbFrame(image_rgb_u8=np.zeros((120, 160, 3), np.uint8), intrinsics=small, timestamp_s=0.0)
    with pytest.raises(ShapeError):
        vo.update(other)
    bad_depth = DepthMap.from_raw(np.ones((120, 160), np.float32), small)
    with pytest.raises(ShapeError, match="depth0"):
        vo.start(seq_qvga.frames[0], bad_depth)
    vo.reset()
    with pytest.raises(InputError):
        vo.update(seq_qvga.frames[1])


@pytest.mark.slow
def test_approach_vga_accuracy_and_keyframes(seq_vga):
    """45 frames at 640x480 from 45 cm to 3 cm: ATE <= 1 cm, final error < 1 cm, F0's points all leave the view."""
    vo = AnchoredOdometry()
    results, stats = run(vo, seq_vga)
    assert all(r.tracking_ok for r in results)
    err = position_errors(results, seq_vga.poses)
    ate = float(np.sqrt(np.mean(err**2)))
    assert ate <= 0.01
    assert err[-1] < 0.01
    # Much better than the bound in practice (sub-millimetre on exact renderings).
    assert ate < 0.002
    # Rotation error stays small as well.
    R_err = [
        np.rad2deg(np.arccos(np.clip((np.trace(r.T_world_cam[:3, :3].T @ T[:3, :3]) - 1) / 2, -1, 1)))
        for r, T in zip(results, seq_vga.poses, strict=True)
    ]
    assert max(R_err) < 0.5
    # The camera ends ~3 cm from the target: F0's anchored points have left the view (GT check) and the
    # odometer kept tracking on points added at keyframes.
    assert np.linalg.norm(seq_vga.poses[-1][:3, 3] - seq_vga.demo.target.grasp_point_m) < 0.035
    assert stats[-1].n_from_f0 == 0
    assert stats[-1].n_keyframes >= 2
    assert stats[-1].n_inliers >= AnchoredConfig().min_inliers
    f0_points = seq_vga.intrinsics.unproject_depth(seq_vga.depth0.depth_m)[seq_vga.depth0.valid_mask]
    T_last = seq_vga.poses[-1]
    pc = (f0_points - T_last[:3, 3]) @ T_last[:3, :3]
    uv, z = seq_vga.intrinsics.project(pc)
    in_view = (z > 0) & (uv[:, 0] >= 0) & (uv[:, 0] < 639.5) & (uv[:, 1] >= 0) & (uv[:, 1] < 479.5)
    ij = np.rint(uv[in_view]).astype(int)
    visible = (
        np.abs(seq_vga.depths[-1][ij[:, 1], ij[:, 0]] - z[in_view]) < 0.002
    )  # not hidden behind the target
    assert visible.sum() / len(f0_points) < 0.02  # under 2 % of F0's surface is still seen at the end


def test_approach_qvga_with_sensor_noise(sequence_factory):
    seq = sequence_factory(320, seed=9, n_frames=45, noise_std_u8=2.0)
    results, _ = run(AnchoredOdometry(), seq)
    assert all(r.tracking_ok for r in results)
    err = position_errors(results, seq.poses)
    assert float(np.sqrt(np.mean(err**2))) <= 0.01 and err[-1] < 0.01


def test_lost_on_blank_and_noise_then_recovers(seq_qvga):
    """A uniform frame and a noise frame are not tracked (last good pose kept); tracking resumes after."""
    K = seq_qvga.intrinsics
    blank = RgbFrame(
        image_rgb_u8=np.full((240, 320, 3), 128, np.uint8), intrinsics=K, timestamp_s=0.4, index=12
    )
    noise_img = np.random.default_rng(0).integers(0, 256, size=(240, 320, 3), dtype=np.uint8)
    noise = RgbFrame(image_rgb_u8=noise_img, intrinsics=K, timestamp_s=0.43, index=13)
    frames = list(seq_qvga.frames)
    frames[12], frames[13] = blank, noise  # the camera keeps moving while the two bad frames come in
    vo = AnchoredOdometry()
    results, stats = run(vo, seq_qvga, frames)
    assert all(r.tracking_ok for r in results[:12])
    assert not results[12].tracking_ok and not results[13].tracking_ok
    assert stats[12].reason != "ok" and stats[13].reason != "ok"
    np.testing.assert_array_equal(results[12].T_world_cam, results[11].T_world_cam)
    np.testing.assert_array_equal(results[13].T_world_cam, results[11].T_world_cam)
    assert results[12].n_tracked == 0
    # Recovery: frame 14 is tracked again from frame 11 (three frames of motion), and the approach goes on.
    assert results[14].tracking_ok
    assert all(r.tracking_ok for r in results[14:])
    err = position_errors(results, seq_qvga.poses)
    good = [k for k in range(len(results)) if k not in (12, 13)]
    assert float(np.sqrt(np.mean(err[good] ** 2))) <= 0.01
    assert err[-1] < 0.01


def test_never_tracked_noise_only(seq_qvga):
    """After F0, frames of pure noise never yield an (invented) pose."""
    vo = AnchoredOdometry()
    vo.start(seq_qvga.frames[0], seq_qvga.depth0)
    rng = np.random.default_rng(1)
    for k in range(1, 6):
        img = rng.integers(0, 256, size=(240, 320, 3), dtype=np.uint8)
        r = vo.update(RgbFrame(image_rgb_u8=img, intrinsics=seq_qvga.intrinsics, timestamp_s=k / 30, index=k))
        assert not r.tracking_ok
        np.testing.assert_array_equal(r.T_world_cam, np.eye(4))


def test_blank_reference_frame(seq_qvga):
    """A textureless F0 anchors nothing: start is the identity, and every update reports lost tracking."""
    K = seq_qvga.intrinsics
    blank = RgbFrame(image_rgb_u8=np.full((240, 320, 3), 90, np.uint8), intrinsics=K, timestamp_s=0.0)
    vo = AnchoredOdometry()
    r0 = vo.start(blank, seq_qvga.depth0)
    assert r0.tracking_ok and r0.n_tracked == 0
    r1 = vo.update(seq_qvga.frames[1])
    assert not r1.tracking_ok and vo.last_stats.reason == "too_few_tracks"


def test_deterministic(seq_qvga):
    a, _ = run(AnchoredOdometry(), seq_qvga)
    vo = AnchoredOdometry()
    run(vo, seq_qvga)  # the same instance, used twice: start() must reset everything
    b, _ = run(vo, seq_qvga)
    for ra, rb in zip(a, b, strict=True):
        np.testing.assert_array_equal(ra.T_world_cam, rb.T_world_cam)
        assert ra.tracking_ok == rb.tracking_ok and ra.n_tracked == rb.n_tracked


def test_raycast_anchors_new_points_on_d0(seq_qvga):
    """New keyframe points get the world position of the surface they see (exact poses, exact depth)."""
    surface = D0Surface.from_depth(seq_qvga.depth0, AnchoredConfig())
    K = seq_qvga.intrinsics
    for k in (10, 25, 40):
        T = seq_qvga.poses[k]  # what the pose would be if tracked perfectly
        # Track depths as the odometer would have them: the visible surface of frame k.
        d = seq_qvga.depths[k]
        v, u = np.mgrid[20:220:10, 20:300:10].reshape(2, -1)
        uv = np.stack([u, v], 1).astype(np.float64)
        X_gt_cam = K.unproject(uv, d[v, u].astype(np.float64))
        X_gt = X_gt_cam @ T[:3, :3].T + T[:3, 3]
        X = anchor_on_d0(uv, surface, T, X_gt)
        ok = np.all(np.isfinite(X), axis=1)
        assert ok.mean() > 0.5
        err = np.linalg.norm(X[ok] - X_gt[ok], axis=1)
        assert np.median(err) < 2e-4
        assert np.mean(err < 2e-3) > 0.97  # the rest sit on silhouettes (nearest-pixel GT)
        # Pixels whose surface F0 did not see are rejected, not given a depth.
        X0 = X_gt  # world = F0 camera
        uv0, z0 = K.project(X0)
        inside = (uv0[:, 0] >= 1) & (uv0[:, 0] < 318) & (uv0[:, 1] >= 1) & (uv0[:, 1] < 238)
        idx = np.clip(np.rint(uv0).astype(int), 0, [319, 239])
        d0 = seq_qvga.depth0.depth_m[idx[:, 1], idx[:, 0]]
        hidden = inside & (z0 > d0 + 0.01)
        if hidden.any():
            assert np.mean(ok[hidden]) < 0.1


def test_config_dataclass_is_frozen():
    cfg = AnchoredConfig()
    with pytest.raises(dataclasses.FrozenInstanceError):
        cfg.max_features = 10  # type: ignore[misc]


def test_reprojection_gate_reports_lost(seq_qvga):
    """A pose whose inlier reprojection RMSE exceeds max_rmse_px is rejected, keeping the last good pose."""
    vo = AnchoredOdometry(AnchoredConfig(max_rmse_px=1e-4))
    vo.start(seq_qvga.frames[0], seq_qvga.depth0)
    for f in seq_qvga.frames[1:4]:
        r = vo.update(f)
        assert not r.tracking_ok and vo.last_stats.reason == "reprojection"
        np.testing.assert_array_equal(r.T_world_cam, np.eye(4))
        assert vo.last_stats.reproj_rmse_px > 1e-4


def test_weak_consensus_gate_reports_lost(seq_qvga):
    """A pose explaining too small a share of the followed tracks is rejected, keeping the last good pose."""
    rng = np.random.default_rng(4)
    for fraction, expect_ok in ((0.7, False), (AnchoredConfig().min_inlier_fraction, True)):
        # (without the keyframe map, which holds the points as anchored and would relocalise)
        vo = AnchoredOdometry(AnchoredConfig(min_inlier_fraction=fraction, relocalise=False))
        vo.start(seq_qvga.frames[0], seq_qvga.depth0)
        # Half of the anchored points get a wrong 3D position: at best half of the tracks agree with any pose.
        bad = rng.choice(len(vo._X_world), len(vo._X_world) // 2, replace=False)
        vo._X_world[bad] += rng.normal(0.0, 0.05, (len(bad), 3))
        r = vo.update(seq_qvga.frames[2])
        assert r.tracking_ok == expect_ok, vo.last_stats
        if not expect_ok:
            assert vo.last_stats.reason == "weak_consensus"
            np.testing.assert_array_equal(r.T_world_cam, np.eye(4))
        else:
            assert np.linalg.norm(r.position_m - seq_qvga.poses[2][:3, 3]) < 0.002
        assert 0.3 < vo.last_stats.n_inliers / vo.last_stats.n_followed < 0.7


def test_tolerance_grows_at_close_range():
    """The inlier tolerance is the pixel term plus the metric point uncertainty seen at the point's depth."""
    cfg = AnchoredConfig(ransac_reproj_px=1.5, point_sigma_m=2e-4)
    K = Intrinsics(fx=600.0, fy=600.0, cx=319.5, cy=239.5, width_px=640, height_px=480)
    X = np.array([[0.0, 0.0, 0.5], [0.0, 0.0, 0.03], [0.01, 0.0, 0.02]])
    tol = tolerance_px(np.eye(4), X, K, cfg)
    np.testing.assert_allclose(tol, 1.5 + 600.0 * 2e-4 / np.array([0.5, 0.03, 0.02]), rtol=1e-12)


def test_detect_spreads_corners_into_low_contrast_cells():
    """A soft, low-contrast half of the image gets corners next to a high-contrast half."""
    rng = np.random.default_rng(0)
    import cv2

    strong = rng.integers(0, 256, size=(60, 80)).astype(np.float32)
    weak = 120 + 6 * rng.standard_normal((60, 80)).astype(np.float32)
    img = np.concatenate(
        [
            cv2.resize(strong, (320, 480), interpolation=cv2.INTER_NEAREST),
            cv2.GaussianBlur(cv2.resize(weak, (320, 480), interpolation=cv2.INTER_CUBIC), (0, 0), 3),
        ],
        axis=1,
    )
    gray = np.clip(img, 0, 255).astype(np.uint8)
    mask = np.full(gray.shape, 255, np.uint8)
    pts = detect_corners(gray, mask, 300, AnchoredConfig())
    assert len(pts) == 300
    on_weak = int((pts[:, 0] >= 330).sum())
    # A single global quality threshold (goodFeaturesToTrack) puts (almost) nothing there.
    gftt = cv2.goodFeaturesToTrack(gray, 300, 0.001, 12, blockSize=7).reshape(-1, 2)
    assert int((gftt[:, 0] >= 330).sum()) < 15
    assert on_weak >= 100
    # Corners keep their distance (local maxima over ~min_feature_distance_px).
    d = np.linalg.norm(pts[:, None] - pts[None], axis=2) + np.eye(len(pts)) * 1e9
    assert d.min() > AnchoredConfig().min_feature_distance_px / 2


def test_usable_depth_keeps_grazing_planes_and_drops_edges():
    """A steep plane (a table far away) stays usable; a step and missing depth do not, nor their surroundings."""
    v = np.arange(240, dtype=np.float64)[:, None] * np.ones((1, 320))
    # Plane z = h / ((v - cy)/fy * cos - sin...) : inverse depth affine in v, depth from 0.4 to 2.5 m.
    inv = 1 / 2.5 + (1 / 0.4 - 1 / 2.5) * v / 239.0
    d = (1.0 / inv).astype(np.float32)
    d[100:140, 100:160] = 0.3  # a box in front
    d[200:210, 250:260] = 0.0  # no depth
    ok = usable_depth(d, AnchoredConfig())
    assert ok[5:95, :].all() and ok[145:195, :].all()  # the plane, although its depth changes fast
    assert not ok[98:102, 100:160].any() and not ok[100:140, 98:102].any()  # the box's edges
    assert ok[105:135, 105:155].all()  # the box's face
    assert not ok[198:212, 248:262].any()  # missing depth and its surroundings


def test_smooth_surface_check_rejects_silhouettes(seq_qvga):
    """New pixels whose KLT window straddles a depth discontinuity of the current view are not anchored."""
    surface = D0Surface.from_depth(seq_qvga.depth0, AnchoredConfig())
    K = seq_qvga.intrinsics
    k = 30
    T = seq_qvga.poses[k]
    d = seq_qvga.depths[k]
    v, u = np.mgrid[12:228:3, 12:308:3].reshape(2, -1)
    uv = np.stack([u, v], 1).astype(np.float64)
    X = K.unproject(uv, d[v, u].astype(np.float64)) @ T[:3, :3].T + T[:3, 3]
    r = surface.config.surface_check_px
    win = np.stack([d[v + dv, u + du] for dv in (-r, 0, r) for du in (-r, 0, r)])
    jump = (win.max(0) - win.min(0)) > 0.2 * d[v, u]  # a silhouette inside the window
    # Smooth: inverse depth nearly affine across the window (a plane at any slant, a gently curved surface).
    z = d[v, u]
    flat = (np.abs(z / d[v, u - r] + z / d[v, u + r] - 2) < 0.005) & (
        np.abs(z / d[v - r, u] + z / d[v + r, u] - 2) < 0.005
    )
    flat &= ~jump
    ok = surface.on_smooth_surface(uv, X, T)
    assert jump.sum() > 20 and flat.sum() > 200
    assert ok[jump].mean() < 0.1
    assert ok[flat].mean() > 0.9


def _slanted_edge_image(angle_deg: float = 8.0) -> np.ndarray:
    """(240, 320) uint8: a straight, anti-aliased step edge (the crease of a plain box) on flat grey, no corner."""
    import cv2

    big = np.full((240 * 8, 320 * 8), 70, np.uint8)
    t = np.tan(np.deg2rad(angle_deg))
    v, u = np.mgrid[0 : 240 * 8, 0 : 320 * 8]
    big[u > 160 * 8 + t * (v - 120 * 8)] = 150
    return cv2.resize(big, (320, 240), interpolation=cv2.INTER_AREA)


def test_isotropy_separates_edges_from_corners():
    """The window's eigenvalue ratio is ~0 along a straight edge and high at a corner."""
    from byogg.odometry.anchored.tracking import isotropy

    iso = isotropy(_slanted_edge_image(), 15)
    assert float(iso[60:180, 150:175].max()) < 0.02  # along the edge
    corner = np.full((240, 320), 70, np.uint8)
    corner[120:, 160:] = 150
    assert float(isotropy(corner, 15)[120, 160]) > 0.3


def test_detect_keeps_no_corners_on_a_straight_edge():
    """An anti-aliased straight edge has Shi-Tomasi maxima (its stairs) but no two-dimensional corner."""
    gray = _slanted_edge_image()
    mask = np.full(gray.shape, 255, np.uint8)
    mask[:20], mask[-20:] = 0, 0  # away from where the edge meets the image border
    assert len(detect_corners(gray, mask, 300, AnchoredConfig(min_isotropy=0.0))) >= 5
    assert len(detect_corners(gray, mask, 300, AnchoredConfig())) == 0


def test_needs_keyframe_rate_limits_the_few_tracks_rule():
    """Below keyframe_min_tracks a keyframe comes at most every keyframe_min_interval frames; a fast loss always calls one."""
    from byogg.odometry.anchored.keyframes import needs_keyframe

    cfg = AnchoredConfig(keyframe_min_tracks=150, keyframe_min_fraction=0.6, keyframe_min_interval=3, min_inliers=20)
    assert not needs_keyframe(120, 130, cfg, frames_since=1) and not needs_keyframe(120, 130, cfg, frames_since=2)
    assert needs_keyframe(120, 130, cfg, frames_since=3)
    assert needs_keyframe(70, 130, cfg, frames_since=1)  # under 60 % of the count after the last keyframe
    assert needs_keyframe(39, 40, cfg, frames_since=1)  # under twice min_inliers
    assert not needs_keyframe(200, 210, cfg, frames_since=10)
