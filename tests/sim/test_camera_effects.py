"""Camera effects on an analytic renderer: each effect does what its model says, and only it."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from byogg.errors import ConfigError
from byogg.geometry.camera import Intrinsics
from byogg.geometry.se3 import make_T
from byogg.sim.camera_effects import (
    CAMERA_EFFECT_PRESETS,
    CameraParams,
    CameraSimulator,
    PoseTrack,
    camera_effects_preset,
    decode_render,
    encode,
    jpeg_roundtrip,
    row_weights,
    sensor_noise,
    vignetting_map,
)

K = Intrinsics(fx=200.0, fy=200.0, cx=79.5, cy=59.5, width_px=160, height_px=120)
FPS = 30.0
Z_M = 0.5  # the analytic scene: a plane of vertical stripes 0.5 m ahead
PERIOD_M = 0.15


def _render(T: np.ndarray) -> np.ndarray:
    """A fronto-parallel plane with a smooth stripe pattern along x, seen from a camera translated by T (no rotation)."""
    u = np.arange(K.width_px, dtype=np.float64)
    x_m = (u - K.cx) / K.fx * (Z_M - T[2, 3]) + T[0, 3]  # the plane point each column sees
    row = 0.5 + 0.45 * np.tanh(6.0 * np.sin(2 * np.pi * x_m / PERIOD_M))
    img = np.broadcast_to((row * 255)[None, :, None], (K.height_px, K.width_px, 3))
    return np.ascontiguousarray(np.round(img)).astype(np.uint8)


def _lateral(speed_mps: float, n: int = 5) -> np.ndarray:
    return np.stack([make_T(np.eye(3), [speed_mps * k / FPS, 0.0, 0.0]) for k in range(n)])


def _frame(params: CameraParams, speed_mps: float = 0.0, k: int = 2, seed=0, n: int = 5, render=_render) -> np.ndarray:
    cam = CameraSimulator(params, K, _lateral(speed_mps, n), FPS, seed)
    out = None
    for i in range(k + 1):
        out = cam.frame(i, render)
    return out


def _edge_width_px(img: np.ndarray) -> float:
    """Mean 10-90 % width of the stripes' rising edges in the middle row (pixels, sub-pixel crossings)."""
    row = img[K.height_px // 2, :, 1].astype(np.float64)
    lo, hi = row.min(), row.max()
    t = (row - lo) / max(hi - lo, 1e-9)

    def cross(level: float, i: int) -> float:
        return i - 1 + (level - t[i - 1]) / (t[i] - t[i - 1])

    widths, start = [], None
    for i in range(1, len(t)):
        if t[i - 1] < 0.1 <= t[i]:
            start = cross(0.1, i)
        if start is not None and t[i - 1] < 0.9 <= t[i]:
            widths.append(cross(0.9, i) - start)
            start = None
    return float(np.mean(widths))


def test_neutral_camera_is_the_render():
    T = _lateral(0.3)
    assert np.array_equal(_frame(CameraParams.neutral(), 0.3), _render(T[2]))
    rgb = np.random.default_rng(0).integers(0, 256, (120, 160, 3), dtype=np.uint8)
    assert np.array_equal(encode(decode_render(rgb), 2.2), rgb)


def test_blur_grows_with_speed_and_exposure_and_zero_exposure_is_sharp():
    sharp = _render(_lateral(0.8)[2])
    p = replace(CameraParams.neutral(), exposure_s=0.0)
    assert np.array_equal(_frame(p, 0.8), sharp)
    w0 = _edge_width_px(sharp)
    widths = {(v, e): _edge_width_px(_frame(replace(p, exposure_s=e), v)) for v in (0.4, 0.8) for e in (0.01, 0.03)}
    assert w0 < widths[(0.4, 0.01)] < widths[(0.8, 0.01)] < widths[(0.8, 0.03)]
    assert widths[(0.4, 0.01)] < widths[(0.4, 0.03)] < widths[(0.8, 0.03)]
    # a box streak of the image motion during the exposure, fx * v * e / z, spreads a sharp edge by 80 % of it
    streak = K.fx * 0.8 * 0.03 / Z_M
    assert widths[(0.8, 0.03)] == pytest.approx(np.hypot(w0, 0.8 * streak), rel=0.2)
    # a still camera does not blur, however long the exposure
    assert np.array_equal(_frame(replace(p, exposure_s=0.03), 0.0), _render(np.eye(4)))


def test_row_weights_integrate_each_rows_window():
    tau, w = row_weights(5, 0.01, 0.02, 9)
    np.testing.assert_allclose(w.sum(1), 1.0)
    np.testing.assert_allclose(tau[[0, -1]], [-0.015, 0.015])
    t_mean = w @ tau  # each row's mean time = its window's centre
    np.testing.assert_allclose(t_mean, np.linspace(-0.01, 0.01, 5), atol=1e-12)
    tau0, w0 = row_weights(5, 0.0, 0.0, 9)
    assert tau0.tolist() == [0.0] and np.all(w0 == 1.0)


def test_rolling_shutter_skews_moving_edges_and_zero_readout_is_global():
    p = CameraParams.neutral()
    glob = _frame(p, 0.4)
    assert np.array_equal(_frame(replace(p, readout_s=0.0), 0.4), glob)
    rs = _frame(replace(p, readout_s=0.03), 0.4)

    def edge_col(img, r):  # sub-pixel column of the first rising 50 % crossing after column 20
        row = img[r, :, 1].astype(np.float64)
        mid = 0.5 * (row.min() + row.max())
        i = next(i for i in range(21, len(row)) if row[i - 1] < mid <= row[i])
        return i - 1 + (mid - row[i - 1]) / (row[i] - row[i - 1])

    top, bottom = edge_col(rs, 0), edge_col(rs, K.height_px - 1)
    # camera moving +x: the pattern moves -x in the image; the last row is read 30 ms after the first
    assert top - bottom == pytest.approx(K.fx * 0.4 * 0.03 / Z_M, abs=0.6)
    assert edge_col(glob, 0) == pytest.approx(edge_col(glob, K.height_px - 1), abs=1e-9)
    # the middle row is read at the frame time: it matches the global shutter there
    mid = K.height_px // 2
    d = rs[mid].astype(int) - glob[mid].astype(int)
    assert np.abs(d).max() <= 6 and np.abs(d).mean() < 1.0


def test_noise_statistics_match_the_model():
    rng = np.random.default_rng(1)
    for level, fw, rn, g in ((0.2, 1000.0, 3.0, 1.0), (0.05, 400.0, 6.0, 2.0)):
        img = np.full((200, 200, 3), level, np.float32)
        out = sensor_noise(img, rng, full_well_e=fw, read_noise_e=rn, gain=g)
        var = g**2 * (level / fw + (rn / fw) ** 2)
        assert out.mean() == pytest.approx(g * level, rel=0.01)
        assert out.var() == pytest.approx(var, rel=0.03)
    # shot noise grows with the signal: Poisson, not a constant Gaussian
    bright = sensor_noise(np.full((200, 200, 3), 0.8, np.float32), rng, full_well_e=1000.0, read_noise_e=0.0).var()
    dark = sensor_noise(np.full((200, 200, 3), 0.1, np.float32), rng, full_well_e=1000.0, read_noise_e=0.0).var()
    assert bright / dark == pytest.approx(8.0, rel=0.06)
    clean = np.full((4, 4, 3), 0.3, np.float32)
    assert np.array_equal(sensor_noise(clean, rng, full_well_e=None, read_noise_e=0.0), clean)


def test_noise_only_changes_noise():
    p = replace(CameraParams.neutral(), full_well_e=2000.0, read_noise_e=2.0)
    a, sharp = _frame(p).astype(int), _render(_lateral(0.0)[2]).astype(int)
    d = a - sharp
    # a few 8-bit steps, about zero-mean (the gamma's curvature biases the encoded mean a little low)
    assert 0.5 < d.std() < 6 and abs(d.mean()) < 1.0
    assert np.array_equal(_frame(p, seed=0), _frame(p, seed=0)) and not np.array_equal(_frame(p, seed=0), _frame(p, seed=1))


def test_vignetting_is_radial_monotone_and_hits_its_corner_value():
    V = vignetting_map(K, 0.4)
    assert V[int(K.cy), int(K.cx)] == pytest.approx(1.0, abs=1e-3)
    corners = [V[0, 0], V[0, -1], V[-1, 0], V[-1, -1]]
    assert min(corners) == pytest.approx(0.6, abs=1e-6)
    v, u = np.mgrid[0:K.height_px, 0:K.width_px]
    r = np.hypot(u - K.cx, v - K.cy).ravel()
    order = np.argsort(r, kind="stable")
    assert np.all(np.diff(V.ravel()[order]) <= 1e-6)  # never brighter farther out
    same_r = np.isclose(r, r[0])
    assert np.ptp(V.ravel()[same_r]) < 1e-6  # a function of the radius only
    assert np.all(vignetting_map(K, 0.0) == 1.0)
    # in a frame: the corners darker by the map, in linear light
    p = replace(CameraParams.neutral(), vignetting=0.4)
    grey = np.full((120, 160, 3), 180, np.uint8)
    out = _frame(p, render=lambda T: grey)
    assert out[60, 80, 0] == 180 and decode_render(out)[0, 0, 0] == pytest.approx(0.6 * decode_render(grey)[0, 0, 0],
                                                                               rel=0.02)


def test_jpeg_quality_100_is_near_identity_and_low_quality_is_not():
    img = _render(_lateral(0.0)[0])
    # grey noise: the 4:2:0 chroma subsampling of a camera's JPEG keeps luma detail, not per-pixel colour
    grain = np.random.default_rng(0).integers(-20, 21, img.shape[:2])[..., None]
    noisy = np.clip(img.astype(int) + grain, 0, 255).astype(np.uint8)

    def psnr(a, b):
        return 10 * np.log10(255**2 / max(np.mean((a.astype(float) - b.astype(float)) ** 2), 1e-12))

    assert psnr(jpeg_roundtrip(img, 100), img) > 45
    assert psnr(jpeg_roundtrip(noisy, 100), noisy) > 38
    assert psnr(jpeg_roundtrip(noisy, 30), noisy) < psnr(jpeg_roundtrip(noisy, 90), noisy) - 5
    assert np.array_equal(jpeg_roundtrip(noisy, 50), jpeg_roundtrip(noisy, 50))


def test_auto_exposure_follows_brightness_with_lag():
    """A scene that darkens 4x at frame 5: the output dims at once, then recovers towards the target, late."""
    level = [200] * 5 + [100] * 40  # 8-bit render values; 100 is about 4.5x darker in linear light
    state = {"k": 0}

    def render(T):
        return np.full((120, 160, 3), level[state["k"]], np.uint8)

    p = replace(CameraParams.neutral(), auto_exposure=True, ae_rate=0.3, ae_delay_frames=2)
    cam = CameraSimulator(p, K, _lateral(0.0, len(level)), FPS, 0)
    means = []
    for k in range(len(level)):
        state["k"] = k
        cam.frame(k, render)
        means.append(cam.records[-1]["metered_mean"])
    gains = [r["gain"] for r in cam.records]
    assert means[0] == pytest.approx(p.ae_target, rel=1e-3)  # converged at frame 0
    assert means[5] < 0.3 * p.ae_target  # the step is seen at once
    assert gains[5] == pytest.approx(gains[0], rel=1e-6) and gains[6] == pytest.approx(gains[0], rel=1e-6)
    assert gains[7] > 1.2 * gains[6]  # the gain moves 2 frames after the step
    assert means[-1] == pytest.approx(p.ae_target, rel=0.02)  # and recovers
    assert max(gains) < 1.25 * gains[-1]  # the late loop overshoots, a little


def test_white_balance_drifts_and_follows_the_scene_colour():
    warm = np.zeros((120, 160, 3), np.uint8)
    warm[:] = (200, 150, 110)
    p = replace(CameraParams.neutral(), auto_white_balance=True, wb_rate=0.2, wb_drift=0.0)
    cam = CameraSimulator(p, K, _lateral(0.0, 20), FPS, 0)
    for k in range(20):
        out = cam.frame(k, lambda T: warm)
    lin = decode_render(out)[0, 0]
    assert lin[0] == pytest.approx(lin[1], rel=0.02) and lin[2] == pytest.approx(lin[1], rel=0.02)  # grey world
    # a purple surface filling the view: the correction stays within what illuminants need (not made grey)
    purple = np.zeros((120, 160, 3), np.uint8)
    purple[:] = (120, 40, 140)
    cam = CameraSimulator(p, K, _lateral(0.0, 30), FPS, 0)
    for k in range(30):
        out = cam.frame(k, lambda T: purple)
    lin = decode_render(out)[0, 0]
    assert lin[1] < 0.3 * min(lin[0], lin[2])
    lr, lb = np.log(np.array(cam.records[-1]["wb_gains"])[[0, 2]])
    assert abs(lr + lb) / 2 == pytest.approx(0.15, abs=1e-6)  # at the tint limit
    drift = replace(p, wb_drift=0.05)
    cam = CameraSimulator(drift, K, _lateral(0.0, 60), FPS, 0)
    for k in range(60):
        cam.frame(k, lambda T: warm)
    g = np.array([r["wb_gains"] for r in cam.records])
    assert np.ptp(np.log(g[:, 0])) > 0.01 and np.all(g[:, 1] == 1.0)


def test_presets_draw_within_ranges_deterministically():
    for name, cfg in CAMERA_EFFECT_PRESETS.items():
        a = cfg.draw(np.random.default_rng(5))
        assert a == cfg.draw(np.random.default_rng(5)) and a != cfg.draw(np.random.default_rng(6))
        assert cfg.exposure_s[0] <= a.exposure_s <= cfg.exposure_s[1]
        assert cfg.jpeg_quality[0] <= a.jpeg_quality <= cfg.jpeg_quality[1]
        assert cfg.vignetting[0] <= a.vignetting <= cfg.vignetting[1], name
        a.check_fps(FPS)  # a preset's readout fits in a frame at 30 fps
    assert camera_effects_preset("off") is None
    assert camera_effects_preset("default", rolling_shutter=False).draw(np.random.default_rng(0)).readout_s == 0.0


def test_bad_input():
    with pytest.raises(ConfigError, match="readout_s"):
        CameraSimulator(replace(CameraParams.neutral(), readout_s=0.04), K, _lateral(0.1), FPS, 0)
    with pytest.raises(ConfigError, match="vignetting"):
        CameraParams(vignetting=1.0)
    with pytest.raises(ConfigError, match="jpeg_quality"):
        CameraParams(jpeg_quality=0)
    with pytest.raises(ConfigError, match="camera_effects"):
        camera_effects_preset("extreme")
    cam = CameraSimulator(CameraParams.neutral(), K, _lateral(0.1), FPS, 0)
    with pytest.raises(ConfigError, match="in order"):
        cam.frame(1, _render)


def test_pose_track_passes_through_the_frames():
    rng = np.random.default_rng(0)
    T = np.stack([make_T(np.eye(3), rng.normal(size=3) * 0.01) for _ in range(6)])
    tr = PoseTrack(T, FPS)
    for k in range(6):
        assert np.array_equal(tr(k / FPS), T[k])
    mid = tr(2.5 / FPS)
    assert np.linalg.norm(mid[:3, 3] - 0.5 * (T[2, :3, 3] + T[3, :3, 3])) < 0.02
    np.testing.assert_allclose(tr(-1.0), T[0])
    np.testing.assert_allclose(tr(10.0), T[-1])
