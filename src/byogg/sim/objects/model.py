"""What a procedural object is: its parts, materials, rest poses, grasp regions, and its catalogue entry.

Object frame (canonical, "upright"): metres, z up, origin at the centre of the object's
axis-aligned bounding box; ``dims_m`` are the box extents along x, y, z.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from byogg.sim.objects.mesh import Mesh

__all__ = ["Part", "RestPose", "MaterialHint", "ObjectModel", "ObjectInfo", "Builder"]

F64 = NDArray[np.float64]


@dataclass(frozen=True)
class Part:
    """One convex-ish piece of an object: a mesh and the material role that paints it."""

    mesh: Mesh
    role: str = "body"


@dataclass(frozen=True)
class RestPose:
    """A stable way for an object to rest on a table.

    Attributes:
        name: e.g. ``"upright"``, ``"side"``.
        R_table_obj: (3, 3) rotation of the object frame before a random yaw about the table normal.
        weight: relative probability.
    """

    name: str
    R_table_obj: F64
    weight: float = 1.0


@dataclass(frozen=True)
class MaterialHint:
    """How to paint a material role.

    Attributes:
        kinds: texture kinds to choose from (:data:`byogg.sim.textures.TEXTURE_KINDS`).
        hue: the real object's hue in [0, 1) (None: any), used with probability ``1 - p_random_colour``.
        sat: saturation range of the real object's colour.
        val: value (brightness) range of the real object's colour.
        texrepeat: texture repetitions per uv unit.
        specular: specular reflectance range.
        shininess: shininess range.
    """

    kinds: tuple[str, ...] = ("label",)
    hue: float | None = None
    sat: tuple[float, float] = (0.4, 0.95)
    val: tuple[float, float] = (0.4, 0.95)
    texrepeat: float = 1.0
    specular: tuple[float, float] = (0.1, 0.5)
    shininess: tuple[float, float] = (0.1, 0.6)


@dataclass(frozen=True)
class ObjectModel:
    """A procedural object ready to be placed in a scene.

    Attributes:
        name: catalogue name.
        category: coarse category (bottle, ball, mug, box, can, fruit, tool, glass, bowl).
        split: ``"known"``, ``"unknown"`` or ``"procedural"`` (see :mod:`byogg.sim.objects`).
        parts: the pieces (meshes in the object frame).
        materials: role -> :class:`MaterialHint`.
        dims_m: (3,) bounding-box extents in the object frame, metres.
        rest_poses: stable resting orientations.
        grasp_aims_obj: (K, 3) metres, object frame: points inside the object a hand aims at (the intended
            grasp regions); the approach ends in front of the surface along a ray towards one of them.
        mass_kg: total mass.
        ycb: the YCB object it imitates, or "".
        approach_elevation_deg: range of the approach's downward angle that suits this object (None: chosen
            from the aim point's height, see :class:`byogg.sim.approach.ApproachConfig`).
    """

    name: str
    category: str
    split: str
    parts: tuple[Part, ...]
    materials: dict[str, MaterialHint]
    dims_m: F64
    rest_poses: tuple[RestPose, ...]
    grasp_aims_obj: F64
    mass_kg: float
    ycb: str = ""
    approach_elevation_deg: tuple[float, float] | None = None

    @property
    def vertices_m(self) -> F64:
        """(V, 3) all part vertices, object frame."""
        return np.concatenate([p.mesh.vertices_m for p in self.parts])

    @property
    def radius_xy_m(self) -> float:
        """Radius of the bounding circle about the z axis, metres."""
        return float(np.linalg.norm(self.vertices_m[:, :2], axis=1).max())


#: Builds an object in its canonical frame: ``(parts, materials, rest poses, grasp aims (K, 3), mass kg)``.
Builder = Callable[[], tuple[list[Part], dict[str, MaterialHint], list[RestPose], F64, float]]


@dataclass(frozen=True)
class ObjectInfo:
    """A catalogue entry: how to build an object and what it is."""

    name: str
    category: str
    split: str
    builder: Builder = field(repr=False)
    ycb: str = ""
    approach_elevation_deg: tuple[float, float] | None = None
