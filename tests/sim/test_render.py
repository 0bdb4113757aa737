"""MuJoCo rendering: the image follows the pinhole K exactly; depth is z-depth in metres."""

from __future__ import annotations

import numpy as np
import pytest

from byogg.errors import ConfigError
from byogg.geometry.camera import D435_640x480, HANNES_640x480, Intrinsics
from byogg.sim.render import SceneRenderer, camera_intrinsic_attributes
from byogg.sim.scene import Scene

mujoco = pytest.importorskip("mujoco")


def _sphere_scene(K: Intrinsics, centres_cv: np.ndarray, radius_px: float = 8.0) -> Scene:
    """Small spheres in front of a camera placed at the MuJoCo origin (its OpenCV frame = world, rotated)."""
    spec = mujoco.MjSpec()
    spec.visual.global_.offwidth = K.width_px
    spec.visual.global_.offheight = K.height_px
    spec.stat.extent = 1.0
    spec.visual.map.znear = 0.002
    spec.visual.map.zfar = 8.0
    spec.visual.quality.offsamples = 0
    for i, p in enumerate(centres_cv):
        r = radius_px * p[2] / K.fx  # about radius_px pixels in the image
        spec.worldbody.add_geom(name=f"s{i}", type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[r, 0, 0], pos=p.tolist())
    cam = spec.worldbody.add_camera(name="eye")
    for k, v in camera_intrinsic_attributes(K).items():
        setattr(cam, k, v)
    m = spec.compile()
    d = mujoco.MjData(m)
    mujoco.mj_forward(m, d)
    labels = np.arange(1, m.ngeom + 1, dtype=np.int32)
    return Scene(model=m, data=d, objects=[], table_top_z_m=0.0, table_size_m=(1.0, 1.0), camera_id=0,
                 geom_label=labels, geom_class=np.zeros(m.ngeom, np.int32), info={})


ODD_K = Intrinsics(fx=250.0, fy=262.0, cx=170.3, cy=101.8, width_px=320, height_px=240)


@pytest.mark.parametrize("K", [HANNES_640x480, D435_640x480, ODD_K], ids=["hannes", "d435", "odd"])
def test_projection_matches_intrinsics(K):
    # points spread over the image, in the OpenCV camera frame
    uv = np.array([[0.5, 0.5], [0.2, 0.25], [0.8, 0.3], [0.25, 0.8], [0.75, 0.75]]) * [K.width_px, K.height_px]
    z = np.array([0.5, 0.6, 0.7, 0.55, 0.8])
    pts = K.unproject(uv, z)
    scene = _sphere_scene(K, pts)
    with SceneRenderer(scene, K) as r:
        out = r.render(np.eye(4), rgb=False)
    for i, (p, uv_i) in enumerate(zip(pts, uv, strict=True)):
        vv, uu = np.nonzero(out.labels == i + 1)
        assert len(uu) > 100
        # the projected silhouette of a small sphere is centred on the projection of its centre (to ~0.1 px)
        np.testing.assert_allclose([uu.mean(), vv.mean()], uv_i, atol=0.3)
        # z-depth (not the ray length): the sphere's smallest z is z_centre - r
        r = scene.model.geom_size[i, 0]
        zmin = out.depth_m[out.labels == i + 1].min()
        assert zmin == pytest.approx(p[2] - r, abs=3e-4)
    # nothing else in view: depth 0, label 0
    bg = out.labels == 0
    assert np.all(out.depth_m[bg] == 0)


def test_depth_is_z_not_range():
    """A wall perpendicular to the optical axis has the same depth in every pixel (range would grow off-axis)."""
    K = ODD_K
    spec = mujoco.MjSpec()
    spec.visual.global_.offwidth, spec.visual.global_.offheight = K.width_px, K.height_px
    spec.stat.extent = 1.0
    spec.visual.map.znear, spec.visual.map.zfar = 0.002, 8.0
    # the OpenCV camera at the world origin (identity pose) looks along world +z; a wall 1.2 m away
    spec.worldbody.add_geom(type=mujoco.mjtGeom.mjGEOM_BOX, size=[3, 3, 0.01], pos=[0, 0, 1.21])
    cam = spec.worldbody.add_camera(name="eye")
    for k, v in camera_intrinsic_attributes(K).items():
        setattr(cam, k, v)
    m = spec.compile()
    d = mujoco.MjData(m)
    mujoco.mj_forward(m, d)
    scene = Scene(model=m, data=d, objects=[], table_top_z_m=0.0, table_size_m=(1, 1), camera_id=0,
                  geom_label=np.zeros(m.ngeom, np.int32), geom_class=np.zeros(m.ngeom, np.int32), info={})
    with SceneRenderer(scene, K) as r:
        out = r.render(np.eye(4), labels=False)
        far = SceneRenderer(scene, K, max_depth_m=1.0)
        out_far = far.render(np.eye(4), labels=False)
        far.close()
    np.testing.assert_allclose(out.depth_m, 1.2, atol=2e-4)
    assert out.rgb.shape == (K.height_px, K.width_px, 3) and out.rgb.dtype == np.uint8
    assert np.all(out_far.depth_m == 0)  # beyond max_depth_m -> no value


def test_attributes_and_mismatch():
    a = camera_intrinsic_attributes(HANNES_640x480)
    assert a["focal_pixel"] == pytest.approx([609.6371, 608.7752])
    assert a["resolution"] == [640, 480]
    scene = _sphere_scene(HANNES_640x480, np.array([[0.0, 0.0, 0.5]]))

    with pytest.raises(ConfigError, match="fx"):
        SceneRenderer(scene, D435_640x480)
