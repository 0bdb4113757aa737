"""Fixtures of the grasp tests (scene helpers live in grasp_scenes.py, a uniquely named module)."""

import math  # noqa: F401
from dataclasses import dataclass, field  # noqa: F401

import numpy as np  # noqa: F401
import pytest
from grasp_scenes import (  # noqa: F401
    FORWARD,
    PITCH,
    RIGHT,
    TABLE_AXIS_DISTANCE_M,
    TABLE_CENTRE,
    TABLE_HEIGHT_M,
    UP,
    Box,
    Cylinder,
    Scene,
    Sphere,
    build_scene,
    make_box,
    make_cylinder,
    make_sphere,
    on_table,
    render,
)

from byogg.geometry.camera import HANNES_640x480, Intrinsics  # noqa: F401
from byogg.pointcloud import CloudConfig, depth_to_cloud  # noqa: F401
from byogg.types import DepthMap, PointCloud  # noqa: F401


@pytest.fixture(scope="session")
def cylinder_scene() -> Scene:
    return build_scene([make_cylinder()], seed=1)


@pytest.fixture(scope="session")
def box_scene() -> Scene:
    return build_scene([make_box(yaw_rad=math.radians(20.0))], seed=2)


@pytest.fixture(scope="session")
def sphere_scene() -> Scene:
    return build_scene([make_sphere()], seed=3)


@pytest.fixture(scope="session")
def wide_box_scene() -> Scene:
    # 0.12 m wide (along RIGHT), 0.05 m deep, 0.10 m tall
    return build_scene([make_box(size_m=(0.12, 0.05, 0.10), yaw_rad=0.0)], seed=4)


@pytest.fixture(scope="session")
def clutter_scene() -> Scene:
    return build_scene(
        [
            make_cylinder(right_m=-0.10, forward_m=0.02),
            make_box(right_m=0.03, forward_m=-0.02, yaw_rad=0.5),
            make_sphere(right_m=0.12, forward_m=0.04),
        ],
        seed=5,
    )


@pytest.fixture(scope="session")
def generator():
    from byogg.grasp import GRASP

    return GRASP.create("antipodal")


def _grasps(scene: Scene, generator, seed: int = 0):
    return generator.generate(scene.cloud, rng=np.random.default_rng(seed))


@pytest.fixture(scope="session")
def cylinder_grasps(cylinder_scene, generator):
    return _grasps(cylinder_scene, generator)


@pytest.fixture(scope="session")
def box_grasps(box_scene, generator):
    return _grasps(box_scene, generator)


@pytest.fixture(scope="session")
def sphere_grasps(sphere_scene, generator):
    return _grasps(sphere_scene, generator)


@pytest.fixture(scope="session")
def wide_box_grasps(wide_box_scene, generator):
    return _grasps(wide_box_scene, generator)


@pytest.fixture(scope="session")
def clutter_grasps(clutter_scene, generator):
    return _grasps(clutter_scene, generator)
