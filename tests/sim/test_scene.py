"""Scenes: objects settle on the table, do not float or interpenetrate; SynV2 randomisation."""

from __future__ import annotations

import numpy as np
import pytest

from byogg.errors import ConfigError
from byogg.geometry.camera import Intrinsics
from byogg.sim.objects import CATALOGUE, object_names
from byogg.sim.scene import (
    CLASS_OBJECT,
    CLASS_TABLE,
    SceneConfig,
    build_scene,
)
from byogg.sim.scene_randomise import randomise_lights, randomise_materials

mujoco = pytest.importorskip("mujoco")

K = Intrinsics(fx=300.0, fy=300.0, cx=159.5, cy=119.5, width_px=320, height_px=240)
FAST = dict(texture_px=32, structure_texture_px=64, shadow_px=256)


def _lowest_above_table(scene) -> list[float]:
    return [float(o.vertices_mj()[:, 2].min() - scene.table_top_z_m) for o in scene.objects]


def _check_resting(scene, tol_m=0.003):
    gaps = _lowest_above_table(scene)
    # every object's lowest point touches the table top (no floating, no sinking)
    assert all(-tol_m <= g <= tol_m for g in gaps), [(o.name, round(g * 1000, 2)) for o, g in zip(scene.objects, gaps, strict=True)]
    # no contact (object-table or object-object) penetrates by more than a few millimetres
    assert scene.max_penetration_m() <= tol_m
    # every object is held up by a contact with the table (resting, not hovering on a neighbour)
    m, d = scene.model, scene.data
    mujoco.mj_forward(m, d)
    touching = set()
    for i in range(d.ncon):
        c = d.contact[i]
        for a, b in ((c.geom1, c.geom2), (c.geom2, c.geom1)):
            if scene.geom_class[a] == CLASS_TABLE and scene.geom_class[b] == CLASS_OBJECT:
                touching.add(int(scene.geom_label[b]))
    assert touching == {o.id for o in scene.objects}


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_cluttered_scene_settles_on_table(seed):
    cfg = SceneConfig(n_objects_min=6, n_objects_max=6, **FAST)
    scene = build_scene(cfg, np.random.default_rng(seed), intrinsics=K, size_wh=K.size_wh)
    assert 2 <= len(scene.objects) <= 6 and scene.target.id == 1
    assert [o.id for o in scene.objects] == list(range(1, len(scene.objects) + 1))
    _check_resting(scene)
    # objects do not overlap each other (their poses are distinct and apart)
    centres = np.array([o.T_mj_obj[:3, 3] for o in scene.objects])
    dist = np.linalg.norm(centres[:, None, :2] - centres[None, :, :2], axis=-1)
    assert (dist[np.triu_indices(len(centres), 1)] > 0.02).all()


def test_every_catalogue_object_rests_stably():
    """Each object alone, in each of its rest poses: it stays on the table after physics settles it."""
    cfg = SceneConfig(n_objects_min=1, n_objects_max=1, **FAST)
    rng = np.random.default_rng(5)
    for name in sorted(CATALOGUE):
        scene = build_scene(cfg, rng, intrinsics=K, size_wh=K.size_wh, target=name)
        assert scene.target.name == name
        _check_resting(scene)


def test_labels_and_split_and_determinism():
    cfg = SceneConfig(n_objects_min=4, n_objects_max=4, split="unknown", **FAST)
    a = build_scene(cfg, np.random.default_rng(11), intrinsics=K, size_wh=K.size_wh)
    b = build_scene(cfg, np.random.default_rng(11), intrinsics=K, size_wh=K.size_wh)
    assert {o.name for o in a.objects} <= set(object_names("unknown"))
    assert [o.name for o in a.objects] == [o.name for o in b.objects]
    np.testing.assert_array_equal(a.data.qpos, b.data.qpos)
    for o in a.objects:
        assert set(a.geom_label[o.geom_ids]) == {o.id}
    assert set(np.unique(a.geom_label)) == {0} | {o.id for o in a.objects}


def test_synv2_randomisation_changes_lights_and_materials():
    cfg = SceneConfig(n_objects_min=2, n_objects_max=2, **FAST)
    scene = build_scene(cfg, np.random.default_rng(3), intrinsics=K, size_wh=K.size_wh)
    m = scene.model
    d0, c0, rgba0 = m.light_dir.copy(), m.light_diffuse.copy(), m.mat_rgba.copy()
    rng = np.random.default_rng(0)
    randomise_lights(scene, rng)
    randomise_materials(scene, rng)
    assert not np.allclose(m.light_dir, d0) and not np.allclose(m.light_diffuse, c0)
    assert not np.allclose(m.mat_rgba, rgba0)
    np.testing.assert_allclose(np.linalg.norm(m.light_dir, axis=1), 1.0, atol=1e-6)
    assert (m.light_castshadow[0] == 1) and m.nlight >= 1


def test_config_validation():
    with pytest.raises(ConfigError, match="n_objects"):
        SceneConfig(n_objects_min=3, n_objects_max=2)
    with pytest.raises(ConfigError, match="objects"):
        SceneConfig(objects=("teapot",))
    with pytest.raises(ConfigError, match="split"):
        SceneConfig(split="train")
