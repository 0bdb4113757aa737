"""The SynV2 depth dataset: files, metric depth, splits, determinism and resume."""

from __future__ import annotations

import json
from dataclasses import replace

import cv2
import numpy as np
import pytest

import byogg.sim.depth_dataset as D
from byogg.errors import ConfigError
from byogg.sim.depth_dataset import (
    VIEW_PRESETS,
    DepthDatasetConfig,
    generate_depth_dataset,
    sample_view,
    view_preset_name,
)
from byogg.sim.objects import object_names
from byogg.sim.scene import (
    SceneConfig,
    build_scene,
)
from byogg.sim.surfaces import surface_preset

pytest.importorskip("mujoco")


@pytest.fixture(scope="module")
def cfg():
    return DepthDatasetConfig(
        width_px=160,
        height_px=120,
        views_per_scene=2,
        scene=SceneConfig(
            n_objects_min=2, n_objects_max=5, texture_px=32, structure_texture_px=64, shadow_px=256
        ),
    )


def test_files_depth_and_split(tmp_path, cfg):
    out = generate_depth_dataset(5, 1, tmp_path / "ds", cfg, split="unknown", workers=1, progress=False)
    rgb = sorted((out / "rgb").glob("*.png"))
    depth = sorted((out / "depth").glob("*.png"))
    assert [p.name for p in rgb] == [f"{i:06d}.png" for i in range(5)] == [p.name for p in depth]
    assert len(list((out / "scenes").glob("*.json"))) == 3  # ceil(5 / 2)
    meta = json.loads((out / "meta.json").read_text())
    assert meta["split"] == "unknown" and meta["n_images"] == 5
    assert (out / "intrinsics.txt").read_text().split()[-2:] == ["160", "120"]
    unknown = set(object_names("unknown"))
    for s in sorted((out / "scenes").glob("*.json")):
        info = json.loads(s.read_text())
        assert {o["name"] for o in info["objects"]} <= unknown
        assert len(info["views"]) == len(info["images"])
    for p in depth:
        d = cv2.imread(str(p), cv2.IMREAD_UNCHANGED)
        assert d.dtype == np.uint16 and d.shape == (120, 160)
        valid = d > 0
        assert valid.mean() >= cfg.min_valid_fraction
        assert 50 <= np.median(d[valid]) <= 3000  # metric millimetres of a tabletop scene
    img = cv2.imread(str(rgb[0]))
    assert img.shape == (120, 160, 3) and img.std() > 5


def test_deterministic_and_resumable(tmp_path, cfg, monkeypatch):
    a = generate_depth_dataset(4, 2, tmp_path / "a", cfg, workers=1, progress=False)
    b = generate_depth_dataset(4, 2, tmp_path / "b", cfg, workers=1, progress=False)
    for sub in ("rgb", "depth", "scenes"):
        for p in sorted((a / sub).iterdir()):
            assert p.read_bytes() == (b / sub / p.name).read_bytes(), p
    # resume: delete one image of scene 1; only that scene is made again
    (a / "rgb" / "000003.png").unlink()
    calls = []
    real = D._scene_task
    monkeypatch.setattr(D, "_scene_task", lambda t: calls.append(t[2]) or real(t))
    generate_depth_dataset(4, 2, a, cfg, workers=1, progress=False)
    assert calls == [1]
    assert (a / "rgb" / "000003.png").read_bytes() == (b / "rgb" / "000003.png").read_bytes()
    calls.clear()
    generate_depth_dataset(4, 2, a, cfg, workers=1, progress=False)
    assert calls == []


def test_synv2_views_vary(tmp_path, cfg):
    out = generate_depth_dataset(
        2, 3, tmp_path / "v", replace(cfg, views_per_scene=2), workers=1, progress=False
    )
    info = json.loads((out / "scenes" / "000000.json").read_text())
    T0, T1 = (np.array(v["T_table_cam"]) for v in info["views"])
    assert np.linalg.norm(T0[:3, 3] - T1[:3, 3]) > 0.01  # a new camera for each view
    assert (T0[:3, 3][2] > 0) and (T1[:3, 3][2] > 0)  # above the table top


def test_config_validation():
    with pytest.raises(ConfigError, match="split"):
        DepthDatasetConfig(split="paper")
    with pytest.raises(ConfigError, match="views_per_scene"):
        DepthDatasetConfig(views_per_scene=0)


@pytest.mark.parametrize("elevation_deg", [(10.0, 88.0), (10.0, 95.0), (-10.0, 40.0), (-10.0, 95.0), (50.0, 20.0)])
def test_elevation_range_checked_at_both_ends(elevation_deg):
    """The elevation range must lie within [-5, 88) deg and be ordered; either end out of range is an error."""
    with pytest.raises(ConfigError, match="elevation_deg"):
        DepthDatasetConfig(elevation_deg=elevation_deg)
    DepthDatasetConfig(elevation_deg=(-5.0, 87.9))  # the widest accepted range


def test_handcam_views_are_reach_starts():
    """``handcam`` views: an object ahead, within the preset's distance, tilt and roll ranges."""

    hc = DepthDatasetConfig(**VIEW_PRESETS["handcam"])
    assert view_preset_name(hc) == "handcam" and view_preset_name(DepthDatasetConfig()) == "synv2"
    assert view_preset_name(replace(hc, roll_deg=45.0)) == "custom"
    rng = np.random.default_rng(0)
    scene = build_scene(
        replace(hc.scene_config(), n_objects_min=3, n_objects_max=3, texture_px=16, structure_texture_px=16),
        rng,
    )
    centres = np.array([o.T_mj_obj[:3, 3] for o in scene.objects])
    rolls, tilts, dists = [], [], []
    for _ in range(60):
        T = sample_view(scene, hc, rng)
        R, p = T[:3, :3], T[:3, 3]
        z, x = R[:, 2], R[:, 0]
        tilts.append(np.degrees(np.arcsin(-z[2])))  # downward angle of the optical axis
        rolls.append(np.degrees(np.arcsin(abs(x[2]))))  # the camera's x axis leaves the horizontal plane
        to_obj = centres - p
        cosang = to_obj @ z / np.linalg.norm(to_obj, axis=1)
        dists.append(np.linalg.norm(to_obj, axis=1)[np.argmax(cosang)])
    lo, hi = hc.elevation_deg
    assert lo - hc.axis_jitter_deg - 1 <= min(tilts) and max(tilts) <= hi + hc.axis_jitter_deg + 1
    assert max(rolls) <= hc.roll_deg + hc.axis_jitter_deg + 1 and np.median(rolls) < 20
    # most views have an object near the optical axis at a reach-start distance
    assert np.median(dists) < hc.distance_m[1] + 0.1 and min(dists) > 0.1


def test_known_and_procedural_split(tmp_path, cfg):
    out = generate_depth_dataset(4, 2, tmp_path / "ds", cfg, split="known+procedural", workers=1, progress=False)
    meta = json.loads((out / "meta.json").read_text())
    assert meta["split"] == "known+procedural"
    assert set(meta["objects"]) == set(object_names("known+procedural"))
    placed = [o for f in sorted((out / "scenes").glob("*.json")) for o in json.loads(f.read_text())["objects"]]
    assert placed and {o["split"] for o in placed} <= {"known", "procedural"}
    assert len(list((out / "rgb").glob("*.png"))) == 4


def test_surfaces_restyle_the_scene_and_are_recorded(tmp_path, cfg):
    plain = generate_depth_dataset(2, seed=5, out=tmp_path / "plain", cfg=replace(cfg, surfaces=surface_preset("plain")),
                                   workers=1, progress=False)
    textured = generate_depth_dataset(2, seed=5, out=tmp_path / "tex", cfg=cfg, workers=1, progress=False)
    a = cv2.imread(str(plain / "rgb" / "000000.png"))
    b = cv2.imread(str(textured / "rgb" / "000000.png"))
    assert a.shape == b.shape and np.abs(a.astype(int) - b).mean() > 1.0  # the same scene, other surfaces
    assert "surfaces" in json.loads((plain / "meta.json").read_text())["config"]
    assert "surfaces" not in json.loads((textured / "meta.json").read_text())["config"]
