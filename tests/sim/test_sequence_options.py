"""The world's options in sequences: camera effects, surfaces, the hand in view (each off by default)."""

from __future__ import annotations

import hashlib
import json
from dataclasses import replace
from pathlib import Path

import cv2
import numpy as np
import pytest
from click.testing import CliRunner

import byogg.cli.synth as synth_cli
from byogg.cli.synth import synth
from byogg.sim.approach import ApproachConfig
from byogg.sim.camera_effects import CAMERA_EFFECT_PRESETS, CameraParams
from byogg.sim.hand_in_view import HAND_LABEL, HandInView, HandInViewConfig
from byogg.sim.render import SceneRenderer
from byogg.sim.scene import build_scene
from byogg.sim.sequences import generate_sequence
from byogg.sim.surfaces import SURFACE_PRESETS, Surfacer

pytest.importorskip("mujoco")

SEED = (3, 1)


def _digest(folder: Path, sub: str = "") -> dict[str, str]:
    root = folder / sub if sub else folder
    return {str(p.relative_to(folder)): hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(root.rglob("*")) if p.is_file()}


@pytest.fixture(scope="module")
def tiny_cfg(small_seq_cfg):
    return replace(small_seq_cfg, width_px=160, height_px=120, approach=ApproachConfig(n_frames=(8, 10), hold_frames=(1, 2)))


@pytest.fixture(scope="module")
def plain_seq(tiny_cfg, tmp_path_factory):
    return generate_sequence(tiny_cfg, SEED, tmp_path_factory.mktemp("opt") / "off")


@pytest.fixture(scope="module")
def strong_seq(tiny_cfg, tmp_path_factory):
    cfg = replace(tiny_cfg, camera_effects=CAMERA_EFFECT_PRESETS["strong"])
    return generate_sequence(cfg, SEED, tmp_path_factory.mktemp("opt") / "strong")


def test_options_off_leave_no_trace_in_meta(plain_seq):
    meta = json.loads((plain_seq / "meta.json").read_text())
    for key in ("camera_effects", "surfaces", "hand"):
        assert key not in meta and key not in meta["config"] and key not in meta["scene"]
    assert not (plain_seq / "truth" / "camera.json").exists()


def test_camera_effects_change_only_rgb(plain_seq, strong_seq):
    off, on = _digest(plain_seq), _digest(strong_seq)
    rgb = [k for k in off if k.startswith("rgb/")]
    same = [k for k in off if not k.startswith("rgb/") and k != "meta.json"]
    assert len(rgb) >= 8 and len(same) > len(rgb)  # depth/, truth/seg, truth/*.json, poses.txt, intrinsics.txt
    assert all(off[k] == on[k] for k in same)  # depth and ground truth: the clean render
    assert all(off[k] != on[k] for k in rgb)
    a = cv2.imread(str(plain_seq / "rgb" / "000004.png")).astype(int)
    b = cv2.imread(str(strong_seq / "rgb" / "000004.png")).astype(int)
    assert 2 < np.abs(a - b).mean() < 60  # a different camera, the same scene


def test_camera_effects_are_recorded_and_deterministic(tiny_cfg, strong_seq, tmp_path):
    meta = json.loads((strong_seq / "meta.json").read_text())
    fx = meta["camera_effects"]
    assert fx["preset"] == "strong"
    values = {k: v for k, v in fx.items() if k != "preset"}
    params = CameraParams(**{k: tuple(v) if isinstance(v, list) else v for k, v in values.items()})
    ranges = CAMERA_EFFECT_PRESETS["strong"]
    assert ranges.exposure_s[0] <= params.exposure_s <= ranges.exposure_s[1]
    assert ranges.jpeg_quality[0] <= params.jpeg_quality <= ranges.jpeg_quality[1]
    assert meta["config"]["camera_effects"]["preset"] == "strong"
    frames = json.loads((strong_seq / "truth" / "camera.json").read_text())["frames"]
    assert [f["frame"] for f in frames] == list(range(meta["n_frames"]))
    assert max(f["subframes"] for f in frames) > 1 and all(f["gain"] > 0 for f in frames)
    again = generate_sequence(replace(tiny_cfg, camera_effects=CAMERA_EFFECT_PRESETS["strong"]), SEED, tmp_path / "b")
    assert _digest(again) == _digest(strong_seq)
    other = generate_sequence(replace(tiny_cfg, camera_effects=CAMERA_EFFECT_PRESETS["strong"]), (3, 2), tmp_path / "c")
    assert json.loads((other / "meta.json").read_text())["camera_effects"] != fx


@pytest.mark.parametrize("kind", ["plain", "glossy", "repetitive"])
def test_surfaces_restyle_materials_and_keep_the_scene(small_seq_cfg, kind):
    K = small_seq_cfg.intrinsics()
    base = build_scene(small_seq_cfg.scene, np.random.default_rng(4), intrinsics=K, size_wh=K.size_wh)
    surf = Surfacer(SURFACE_PRESETS[kind], np.random.default_rng(9))
    s = build_scene(small_seq_cfg.scene, np.random.default_rng(4), intrinsics=K, size_wh=K.size_wh, surfaces=surf)
    # the layout and the objects are the scene's own draws: the same with and without surfaces
    assert [o.name for o in s.objects] == [o.name for o in base.objects]
    for a, b in zip(s.objects, base.objects, strict=True):
        np.testing.assert_allclose(a.T_mj_obj, b.T_mj_obj, atol=1e-9)
    info = s.info["surfaces"]
    assert info["table"] == kind and set(info["objects"]) == {kind}
    m = s.model
    mat = m.material("mat_table").id
    tex = m.mat_texid[mat][1]  # the RGB role
    img = m.tex_data[m.tex_adr[tex]: m.tex_adr[tex] + m.tex_width[tex] * m.tex_height[tex] * 3].reshape(
        m.tex_height[tex], m.tex_width[tex], 3)
    if kind == "plain":
        assert np.ptp(img.reshape(-1, 3), axis=0).max() == 0  # one colour
        assert m.mat_specular[mat] <= 0.2
    elif kind == "glossy":
        assert m.mat_reflectance[mat] >= 0.15 and m.mat_specular[mat] >= 0.7 and m.mat_shininess[mat] >= 0.8
    else:
        cells = info["values"]["table"]["cells"]
        c = img.shape[0] // cells
        assert np.array_equal(img[:c, :c], img[c:2 * c, c:2 * c])  # one motif, repeated exactly
        assert np.ptp(img.reshape(-1, 3), axis=0).max() > 30


def test_surfaces_keep_the_sequences_geometry(tiny_cfg, plain_seq, tmp_path):
    seq = generate_sequence(replace(tiny_cfg, surfaces=SURFACE_PRESETS["plain"]), SEED, tmp_path / "plain")
    meta = json.loads((seq / "meta.json").read_text())
    assert meta["scene"]["surfaces"]["table"] == "plain" and meta["config"]["surfaces"]
    off, on = _digest(plain_seq), _digest(seq)
    for k in off:
        if k.startswith(("depth/", "truth/seg/")) or k in ("poses.txt", "truth/objects.json"):
            assert off[k] == on[k], k  # the same scene and reach: only the materials differ
    assert sum(off[k] != on[k] for k in off if k.startswith("rgb/")) >= 8


def test_hand_in_view_is_in_rgb_depth_and_seg(tiny_cfg, plain_seq, tmp_path):
    cfg = replace(tiny_cfg, hand=HandInViewConfig(borders=("bottom",), n_fingers=(2, 2), p_palm=1.0))
    seq = generate_sequence(cfg, SEED, tmp_path / "hand")
    meta = json.loads((seq / "meta.json").read_text())
    assert meta["scene"]["hand"]["in_view"] and meta["scene"]["hand"]["border"] == "bottom"
    assert json.loads((seq / "truth" / "objects.json").read_text())["ids"][str(HAND_LABEL)]
    assert (seq / "poses.txt").read_bytes() == (plain_seq / "poses.txt").read_bytes()
    seg = cv2.imread(str(seq / "truth" / "seg" / "000000.png"), cv2.IMREAD_UNCHANGED)
    depth = cv2.imread(str(seq / "depth" / "000000.png"), cv2.IMREAD_UNCHANGED)
    depth_off = cv2.imread(str(plain_seq / "depth" / "000000.png"), cv2.IMREAD_UNCHANGED)
    hand = seg == HAND_LABEL
    rows = hand.mean(1)
    assert rows[-1] > 0.3 and rows[: len(rows) // 2].max() == 0  # at the bottom border only
    assert 5 <= depth[hand].min() and depth[hand].max() <= 100  # mm: a few centimetres ahead of the lens
    assert np.array_equal(depth[~hand], depth_off[~hand])  # the rest of the depth is the scene's
    rgb = cv2.imread(str(seq / "rgb" / "000000.png"))
    rgb_off = cv2.imread(str(plain_seq / "rgb" / "000000.png"))
    assert np.abs(rgb[hand].astype(int) - rgb_off[hand].astype(int)).mean() > 10


def test_hand_geometry_reaches_as_drawn(small_seq_cfg):
    K = small_seq_cfg.intrinsics()
    hand = HandInView(HandInViewConfig(borders=("left",), n_fingers=(1, 1), reach=(0.1, 0.1), p_palm=0.0),
                      np.random.default_rng(0), K)
    scene = build_scene(small_seq_cfg.scene, np.random.default_rng(4), intrinsics=K, size_wh=K.size_wh, hand=hand)
    with SceneRenderer(scene, K) as r:
        T = np.eye(4)
        T[:3, 3] = [0.0, 0.0, 10.0]  # above the room, looking down: nothing but the hand in view
        T[:3, :3] = np.diag([1.0, -1.0, -1.0])
        hand.place(r.data, T)
        o = r.render(T)
    cols = np.nonzero((o.labels == HAND_LABEL).any(0))[0]
    assert cols.min() == 0 and cols.max() == pytest.approx(0.1 * K.width_px, abs=2)


def test_cli_options(tmp_path, monkeypatch):
    """The options reach the sequence config (generation itself is tested above)."""
    seen = []
    monkeypatch.setattr(synth_cli, "generate_sequences", lambda n, seed, out, cfg, **kw: seen.append(cfg) or [])
    args = ["sequences", "--n", "1", "--out", str(tmp_path / "s"), "--workers", "1", "--no-progress"]
    r = CliRunner().invoke(synth, [*args, "--camera-effects", "strong", "--surfaces", "repetitive", "--hand-in-view"])
    assert r.exit_code == 0, r.output + repr(r.exception)
    cfg = seen[-1]
    assert cfg.camera_effects == CAMERA_EFFECT_PRESETS["strong"] and cfg.surfaces == SURFACE_PRESETS["repetitive"]
    assert cfg.hand == HandInViewConfig()
    assert CliRunner().invoke(synth, args).exit_code == 0
    assert seen[-1].camera_effects is None and seen[-1].surfaces is None and seen[-1].hand is None
    bad = CliRunner().invoke(synth, [*args, "--camera-effects", "extreme"])
    assert bad.exit_code == 2 and "extreme" in bad.output
