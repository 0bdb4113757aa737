"""Surfaces of the analytic ray-caster: planes, spheres, boxes, cylinders and the scene that lists them.

Each primitive lives in its own local frame, placed by ``T_world_obj`` (maps local points to the
world), and carries a :class:`~byogg.sim.analytic.texture.Texture`. A :class:`Scene` is a tuple of
primitives (their index is the ``seg`` label of a render) lit by one directional light.
Units: metres, radians.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np
from numpy.typing import ArrayLike, NDArray

from byogg.errors import ShapeError
from byogg.sim.analytic.texture import Texture
from byogg.validate import check_positive, check_unit_interval, fail

__all__ = ["Plane", "Sphere", "Box", "Cylinder", "Primitive", "Scene", "check_T"]

F64 = NDArray[np.float64]


def check_T(T: ArrayLike, name: str) -> F64:
    """A read-only (4, 4) float64 copy of ``T`` (a :class:`~byogg.errors.ShapeError` naming ``name`` otherwise)."""
    a = np.asarray(T, dtype=np.float64)
    if a.shape != (4, 4):
        raise ShapeError(f"{name}: expected shape (4, 4), got {a.shape}", expected=(4, 4), actual=a.shape)
    a = a.copy()
    a.flags.writeable = False
    return a


@dataclass(frozen=True, slots=True, kw_only=True, eq=False)
class Plane:
    """The plane ``z = 0`` of its local frame (normal +z local), infinite or a finite rectangle.

    Attributes:
        T_world_obj: (4, 4) pose of the plane frame.
        texture: surface texture (``u, v`` = local x, y).
        half_size_m: optional (2,) half extents along local x and y; None = infinite.
        name: label.
    """

    T_world_obj: F64
    texture: Texture
    half_size_m: tuple[float, float] | None = None
    name: str = "plane"

    def __post_init__(self) -> None:
        object.__setattr__(self, "T_world_obj", check_T(self.T_world_obj, "Plane.T_world_obj"))

    @property
    def bounding_radius_m(self) -> float:
        return math.inf if self.half_size_m is None else float(np.hypot(*self.half_size_m))


@dataclass(frozen=True, slots=True, kw_only=True, eq=False)
class Sphere:
    """A sphere centred at the origin of its local frame.

    Attributes:
        T_world_obj: (4, 4) pose (the rotation orients the texture).
        radius_m: radius.
        texture: surface texture (``u = r * longitude``, ``v = r * colatitude``).
        name: label.
    """

    T_world_obj: F64
    radius_m: float
    texture: Texture
    name: str = "sphere"

    def __post_init__(self) -> None:
        object.__setattr__(self, "T_world_obj", check_T(self.T_world_obj, "Sphere.T_world_obj"))
        check_positive("Sphere.radius_m", self.radius_m)

    @property
    def bounding_radius_m(self) -> float:
        return float(self.radius_m)


@dataclass(frozen=True, slots=True, kw_only=True, eq=False)
class Box:
    """A box, axis-aligned in its local frame, centred at its origin.

    Attributes:
        T_world_obj: (4, 4) pose.
        half_size_m: (3,) half extents along local x, y, z.
        texture: surface texture (each face uses its two in-plane local coordinates).
        name: label.
    """

    T_world_obj: F64
    half_size_m: tuple[float, float, float]
    texture: Texture
    name: str = "box"

    def __post_init__(self) -> None:
        object.__setattr__(self, "T_world_obj", check_T(self.T_world_obj, "Box.T_world_obj"))
        if len(self.half_size_m) != 3 or min(self.half_size_m) <= 0:
            fail("Box.half_size_m", "3 positive values", self.half_size_m)

    @property
    def bounding_radius_m(self) -> float:
        return float(np.linalg.norm(self.half_size_m))


@dataclass(frozen=True, slots=True, kw_only=True, eq=False)
class Cylinder:
    """A closed cylinder with its axis along local z, centred at its origin.

    Attributes:
        T_world_obj: (4, 4) pose (an upright cylinder has local z along the world up).
        radius_m: radius.
        half_height_m: half of the height along local z.
        texture: surface texture (side: ``u = r * angle``, ``v = z``; caps: local x, y).
        name: label.
    """

    T_world_obj: F64
    radius_m: float
    half_height_m: float
    texture: Texture
    name: str = "cylinder"

    def __post_init__(self) -> None:
        object.__setattr__(self, "T_world_obj", check_T(self.T_world_obj, "Cylinder.T_world_obj"))
        check_positive("Cylinder.radius_m", self.radius_m)
        check_positive("Cylinder.half_height_m", self.half_height_m)

    @property
    def bounding_radius_m(self) -> float:
        return float(np.hypot(self.radius_m, self.half_height_m))


Primitive = Plane | Sphere | Box | Cylinder


@dataclass(frozen=True, slots=True, kw_only=True, eq=False)
class Scene:
    """A list of primitives lit by one directional light.

    Attributes:
        primitives: the surfaces; their index is the ``seg`` label.
        light_dir: (3,) unit vector toward the light, world frame.
        ambient: ambient fraction of the lighting in [0, 1].
        background_u8: RGB of pixels that hit nothing.
    """

    primitives: tuple[Primitive, ...]
    light_dir: tuple[float, float, float] = (0.3, -0.8, -0.5)
    ambient: float = 0.35
    background_u8: tuple[int, int, int] = (0, 0, 0)

    def __post_init__(self) -> None:
        ld = np.asarray(self.light_dir, dtype=np.float64)
        n = float(np.linalg.norm(ld))
        if ld.shape != (3,) or n < 1e-9:
            fail("Scene.light_dir", "a non-zero 3-vector", self.light_dir)
        object.__setattr__(self, "light_dir", tuple(float(x) for x in ld / n))
        object.__setattr__(self, "primitives", tuple(self.primitives))
        check_unit_interval("Scene.ambient", self.ambient)

    def transformed(self, T_new_world: ArrayLike) -> Scene:
        """The same scene expressed in another frame (``p_new = T_new_world @ p_world``)."""
        T = check_T(T_new_world, "T_new_world")
        prims = tuple(replace(p, T_world_obj=T @ p.T_world_obj) for p in self.primitives)
        light = T[:3, :3] @ np.asarray(self.light_dir)
        return replace(self, primitives=prims, light_dir=tuple(float(x) for x in light))

