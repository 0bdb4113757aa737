"""A ready-made random table-top scene for the analytic renderer, seen from the start of a reach.

:func:`make_demo_scene` draws a textured table and back wall, a target object (a box, an upright
cylinder or a sphere, 6-9 cm) and a few distractors, then a camera looking at the target; the
scene is returned in that camera's frame, so frame 0 of a demo approach has the identity pose.
Units: metres, radians; camera frames are OpenCV (x right, y down, z forward).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from byogg.errors import ConfigError
from byogg.geometry.se3 import inverse, make_T, rot_z, so3_exp
from byogg.sim.analytic.primitives import Box, Cylinder, Plane, Primitive, Scene, Sphere
from byogg.sim.analytic.raycast import cast_ray, surface_at
from byogg.sim.analytic.texture import Texture
from byogg.sim.analytic.trajectory import approach_trajectory, look_at
from byogg.validate import check_one_of, check_range

__all__ = ["TargetInfo", "DemoScene", "make_demo_scene"]

F64 = NDArray[np.float64]
_KINDS = ("box", "cylinder", "sphere")
_TARGET_INDEX = 2  # the primitives are table, wall, target, distractors


@dataclass(frozen=True, slots=True, kw_only=True)
class TargetInfo:
    """The object a demo approach reaches for (all vectors in the scene's world frame).

    Attributes:
        index: index of the object in ``scene.primitives`` (= its ``seg`` label).
        name: its label.
        kind: ``"sphere"``, ``"box"`` or ``"cylinder"``.
        centre_m: (3,) centre of the primitive.
        grasp_point_m: (3,) a point of its surface seen from frame 0 (where the approach ends).
        normal: (3,) outward unit surface normal at ``grasp_point_m``.
        size_m: (3,) extents of its local bounding box (full sizes, not half).
    """

    index: int
    name: str
    kind: str
    centre_m: F64
    grasp_point_m: F64
    normal: F64
    size_m: F64


@dataclass(frozen=True, slots=True, kw_only=True)
class DemoScene:
    """A table-top scene expressed in the frame of a camera looking at a target object.

    Attributes:
        scene: the scene, world = camera frame of frame 0 (render it with ``T_world_cam = I``
            to get frame 0).
        target: the object to reach.
        T_table_world: (4, 4) maps world (frame-0 camera) points to the table frame (origin on
            the table top under the target, z up, y toward the back wall).
        start_distance_m: distance from the frame-0 camera centre to the grasp point.
    """

    scene: Scene
    target: TargetInfo
    T_table_world: F64
    start_distance_m: float

    def trajectory(self, rng: np.random.Generator | None = None, **kwargs: object) -> list[F64]:
        """:func:`approach_trajectory` toward the target's grasp point (keyword arguments passed on)."""
        return approach_trajectory(self.target.grasp_point_m, rng=rng, **kwargs)  # type: ignore[arg-type]


def _object_pose(x: float, y: float, z: float, yaw: float) -> F64:
    return make_T(rot_z(yaw), np.array([x, y, z]))



def _random_object(rng: np.random.Generator, kind: str, x: float, y: float, size: float, name: str) -> Primitive:
    """A textured box, upright cylinder or sphere of about ``size`` standing on the table at ``(x, y)``."""
    tex = Texture.random(rng, kind="blobs" if name == "target" else None, feature_m=rng.uniform(0.005, 0.009))
    yaw = float(rng.uniform(-np.pi, np.pi))
    if kind == "box":
        hs = (
            0.5 * size * rng.uniform(0.8, 1.2),
            0.5 * size * rng.uniform(0.8, 1.2),
            0.5 * size * rng.uniform(0.9, 1.6),
        )
        return Box(T_world_obj=_object_pose(x, y, hs[2], yaw), half_size_m=hs, texture=tex, name=name)
    if kind == "cylinder":
        r, hh = 0.5 * size * rng.uniform(0.8, 1.0), 0.5 * size * rng.uniform(1.0, 1.8)
        return Cylinder(
            T_world_obj=_object_pose(x, y, hh, yaw), radius_m=r, half_height_m=hh, texture=tex, name=name
        )
    r = 0.5 * size
    R = so3_exp(rng.normal(size=3))
    return Sphere(T_world_obj=make_T(R, np.array([x, y, r])), radius_m=r, texture=tex, name=name)


def _random_layout(rng: np.random.Generator, kind: str, n_distractors: int) -> list[Primitive]:
    """Table (the plane z = 0), back wall, the target at the origin, then the distractors that found room."""
    table = Plane(
        T_world_obj=np.eye(4),
        texture=Texture.random(
            rng, kind="noise" if rng.random() < 0.5 else "blobs", feature_m=0.012, texel_m=0.4e-3
        ),
        name="table",
    )
    wall_y = float(rng.uniform(0.25, 0.4))
    T_wall = make_T(np.array([[1.0, 0, 0], [0, 0, -1.0], [0, 1.0, 0]]), np.array([0.0, wall_y, 0.0]))
    wall = Plane(T_world_obj=T_wall, texture=Texture.random(rng, feature_m=0.02, texel_m=0.6e-3), name="wall")
    target = _random_object(rng, kind, 0.0, 0.0, float(rng.uniform(0.06, 0.09)), "target")
    prims: list[Primitive] = [table, wall, target]
    placed = [(0.0, 0.0, target.bounding_radius_m)]
    for j in range(n_distractors):
        for _ in range(50):
            x, y = float(rng.uniform(-0.3, 0.3)), float(rng.uniform(-0.05, wall_y - 0.06))
            size = float(rng.uniform(0.04, 0.08))
            if all(np.hypot(x - px, y - py) > pr + 0.8 * size + 0.03 for px, py, pr in placed):
                obj = _random_object(rng, _KINDS[int(rng.integers(3))], x, y, size, f"object_{j}")
                prims.append(obj)
                placed.append((x, y, obj.bounding_radius_m))
                break
    return prims


def _frame0_camera(
    rng: np.random.Generator, scene: Scene, start_distance_m: float
) -> tuple[F64, F64, F64] | None:
    """Camera of frame 0 in front of the target (-y side), above the table: ``(eye, grasp point, T_table_cam0)``.

    None when the target is not the first surface seen or the camera would be too low (the caller
    draws another layout).
    """
    target = scene.primitives[_TARGET_INDEX]
    elev = float(rng.uniform(np.deg2rad(30), np.deg2rad(50)))
    azim = float(rng.uniform(np.deg2rad(-20), np.deg2rad(20)))
    centre = target.T_world_obj[:3, 3]
    aim = centre + np.array([0.0, 0.0, 0.2 * target.bounding_radius_m])
    view = np.array([np.sin(azim) * np.cos(elev), np.cos(azim) * np.cos(elev), -np.sin(elev)])
    # Grasp point: where the ray from the camera toward the aim point meets the target.
    eye_guess = aim - start_distance_m * view
    t_hit, hit_i = cast_ray(scene, eye_guess, view)
    if hit_i != _TARGET_INDEX:
        return None  # something else in front of the target
    grasp = eye_guess + t_hit * view
    eye = grasp - start_distance_m * view
    if eye[2] < 0.05:
        return None
    # Look slightly off the grasp point so the target is not exactly centred.
    jitter = rng.normal(0.0, 0.01, size=3)
    T_table_cam0 = look_at(eye, grasp + jitter, down=(0.0, 0.0, -1.0))
    t_chk, i_chk = cast_ray(scene, eye, grasp - eye)
    if i_chk != _TARGET_INDEX or abs(t_chk - 1.0) > 1e-6:
        return None
    return eye, grasp, T_table_cam0


def _corridor_clear(others: list[Primitive], eye: F64, grasp: F64) -> bool:
    """Whether the approach corridor keeps 4 cm from the other objects (room for the sideways bump)."""
    path = eye[None, :] + np.linspace(0.0, 1.0, 60)[:, None] * (grasp - eye)[None, :]
    return not any(
        np.min(np.linalg.norm(path - p.T_world_obj[:3, 3], axis=1)) < p.bounding_radius_m + 0.04 for p in others
    )


def _target_info(target: Primitive, kind: str, grasp: F64, T_cam0_table: F64) -> TargetInfo:
    """The target's centre, grasp point, outward normal and size, in the frame-0 camera frame."""
    centre = target.T_world_obj[:3, 3]
    # Outward normal at the grasp point, in the target's local frame, then the world.
    p_l = (grasp - centre) @ target.T_world_obj[:3, :3]
    nx, ny, nz, _, _ = surface_at(target, p_l[0:1], p_l[1:2], p_l[2:3])
    n_l = np.array([nx[0], ny[0], nz[0]])
    n_w = T_cam0_table[:3, :3] @ (target.T_world_obj[:3, :3] @ n_l)
    if isinstance(target, Box):
        size = 2.0 * np.asarray(target.half_size_m)
    elif isinstance(target, Cylinder):
        size = np.array([2 * target.radius_m, 2 * target.radius_m, 2 * target.half_height_m])
    else:
        size = np.full(3, 2 * target.radius_m)  # type: ignore[union-attr]
    return TargetInfo(
        index=_TARGET_INDEX,
        name="target",
        kind=kind,
        centre_m=T_cam0_table[:3, :3] @ centre + T_cam0_table[:3, 3],
        grasp_point_m=T_cam0_table[:3, :3] @ grasp + T_cam0_table[:3, 3],
        normal=n_w / np.linalg.norm(n_w),
        size_m=size,
    )


def make_demo_scene(
    rng: np.random.Generator,
    *,
    start_distance_m: float = 0.45,
    n_distractors: int = 3,
    target_kind: str | None = None,
) -> DemoScene:
    """A random table-top scene with a target object in front of the camera of frame 0.

    The scene: a textured table (plane), a textured back wall, the target (a box, an upright
    cylinder or a sphere, 6-9 cm) and ``n_distractors`` other objects. Frame 0's camera looks
    at the target from ``start_distance_m`` (elevation 30-50 degrees, azimuth within 20
    degrees), and the scene is returned in that camera's frame, so frame 0 has the identity pose.

    Args:
        rng: the only source of randomness.
        start_distance_m: distance from the frame-0 camera centre to the grasp point.
        n_distractors: number of other objects on the table.
        target_kind: ``"box"``, ``"cylinder"`` or ``"sphere"``; random when None.

    Returns:
        The demo scene with its target information.

    Raises:
        ConfigError: on a bad kind or distance.
    """
    if target_kind is not None:
        check_one_of("make_demo_scene.target_kind", target_kind, _KINDS)
    check_range("make_demo_scene.start_distance_m", start_distance_m, 0.1, 2.0)
    kind = target_kind or _KINDS[int(rng.integers(3))]
    for _attempt in range(100):
        prims = _random_layout(rng, kind, n_distractors)
        scene_t = Scene(primitives=tuple(prims), light_dir=(0.4, -0.5, 0.75))
        view = _frame0_camera(rng, scene_t, start_distance_m)
        if view is None:
            continue  # try another layout
        eye, grasp, T_table_cam0 = view
        if not _corridor_clear(prims[_TARGET_INDEX + 1 :], eye, grasp):
            continue
        T_cam0_table = inverse(T_table_cam0)
        return DemoScene(
            scene=scene_t.transformed(T_cam0_table),
            target=_target_info(prims[_TARGET_INDEX], kind, grasp, T_cam0_table),
            T_table_world=T_table_cam0,
            start_distance_m=float(start_distance_m),
        )
    raise ConfigError("make_demo_scene: could not place a visible target in 100 attempts")  # pragma: no cover
