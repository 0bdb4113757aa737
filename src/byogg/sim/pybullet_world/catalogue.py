"""Objects of the pybullet world: meshes shipped with pybullet (``pybullet_data``), none of them in the MuJoCo world.

Named objects (a straight-walled mug, a duck, a teddy, a toy brick, a Jenga block, a domino, two balls, a
cube, a toy cylinder and prism, a torus, a bunny, a frustum) and the 1000 procedurally
generated graspable "blobs" of ``pybullet_data/random_urdfs`` (``blob_000`` .. ``blob_999``,
each a union of convex pieces). Meshes are read with trimesh (the OBJ files as shipped),
rotated to stand upright (z up), scaled to a hand-sized object and centred on their bounding
box.

Object frame (as in the sequence contract's ``truth/objects.json``): origin at the centre of
the bounding box, z up when upright; metres. An object keeps its own texture when pybullet
ships one for it (``texture``); the others get a procedural one
(:mod:`byogg.sim.pybullet_world.textures`) through box-projected texture coordinates.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from byogg.errors import ConfigError, require_package
from byogg.geometry.se3 import rot_x
from byogg.validate import check_one_of

__all__ = ["ObjectSpec", "BulletObjectModel", "CATALOGUE", "NAMED", "N_BLOBS", "object_names", "spec_for",
           "load_object", "data_path"]

F64 = NDArray[np.float64]

N_BLOBS = 1000  # pybullet_data/random_urdfs/000 .. 999
_BLOB_SCALE = 0.015  # the scale of the blobs' own URDFs
_BLOB_MAX_M = 0.13  # larger blobs are scaled down to this largest side


@dataclass(frozen=True)
class ObjectSpec:
    """Where a catalogue object's mesh is and how it is made hand-sized.

    Attributes:
        name: catalogue name.
        mesh: OBJ path relative to ``pybullet_data``.
        category: a coarse kind (for meta files).
        size_m: largest side after scaling (None: ``scale`` is used as is).
        scale: per-axis scale of the mesh's own units (applied before ``size_m``).
        upright_rx_deg: rotation about x that makes the mesh stand upright, z up.
        texture: an image shipped with pybullet for this mesh's own texture coordinates (None: procedural).
        smooth: shade with smooth vertex normals (False: flat faces).
    """

    name: str
    mesh: str
    category: str
    size_m: float | None = None
    scale: tuple[float, float, float] = (1.0, 1.0, 1.0)
    upright_rx_deg: float = 0.0
    texture: str | None = None
    smooth: bool = False


NAMED: dict[str, ObjectSpec] = {s.name: s for s in (
    ObjectSpec("straight_mug", "objects/mug.obj", "mug", size_m=0.105),
    ObjectSpec("duck", "duck.obj", "toy", size_m=0.085, upright_rx_deg=90.0, texture="duckCM.png", smooth=True),
    ObjectSpec("teddy", "teddy2_VHACD_CHs.obj", "toy", size_m=0.11, upright_rx_deg=90.0),
    ObjectSpec("toy_brick", "lego/lego.obj", "toy", size_m=0.064, upright_rx_deg=90.0),
    ObjectSpec("jenga_block", "jenga/jenga.obj", "block", scale=(0.15, 0.05, 0.03), texture="jenga/jenga.png"),
    ObjectSpec("domino", "domino/domino.obj", "block", scale=(2.0, 2.0, 2.0), texture="domino/domino.jpg"),
    ObjectSpec("checker_ball", "textured_sphere_smooth.obj", "ball", size_m=0.065, texture="checker_huge.gif",
               smooth=True),
    ObjectSpec("soccer_ball", "soccerball.obj", "ball", size_m=0.075, texture="colors16.png", smooth=True),
    ObjectSpec("cube", "cube.obj", "block", size_m=0.05, texture="cube.png"),
    ObjectSpec("toy_cylinder", "toys/cylinder.obj", "toy", scale=(0.9, 0.9, 0.9)),
    ObjectSpec("toy_prism", "toys/prism.obj", "toy", scale=(0.8, 0.8, 0.8)),
    ObjectSpec("torus", "torus/torus_textured.obj", "ring", size_m=0.09, upright_rx_deg=90.0, texture="cube.png",
               smooth=True),
    ObjectSpec("bunny", "bunny.obj", "figure", size_m=0.10, upright_rx_deg=90.0),
    ObjectSpec("frustum", "stone.obj", "block", size_m=0.075),
)}


def _blob_spec(i: int) -> ObjectSpec:
    return ObjectSpec(f"blob_{i:03d}", f"random_urdfs/{i:03d}/{i:03d}.obj", "blob", scale=(_BLOB_SCALE,) * 3)


#: every catalogue name: the named objects, then blob_000 .. blob_999
CATALOGUE: tuple[str, ...] = tuple(NAMED) + tuple(f"blob_{i:03d}" for i in range(N_BLOBS))


def object_names(which: str = "all") -> tuple[str, ...]:
    """Catalogue names: ``"named"`` (the 14 named objects), ``"blobs"`` (the 1000 blobs) or ``"all"``."""
    check_one_of("objects", which, ("named", "blobs", "all"))
    if which == "named":
        return tuple(NAMED)
    if which == "blobs":
        return CATALOGUE[len(NAMED):]
    return CATALOGUE


def spec_for(name: str) -> ObjectSpec:
    """The :class:`ObjectSpec` of a catalogue name.

    Raises:
        ConfigError: a name not in the catalogue.
    """
    if name in NAMED:
        return NAMED[name]
    if name.startswith("blob_") and name[5:].isdigit() and 0 <= int(name[5:]) < N_BLOBS and len(name) == 8:
        return _blob_spec(int(name[5:]))
    raise ConfigError(f"objects: expected names of the pybullet catalogue (straight_mug, duck, ..., blob_000 .. blob_999), "
                      f"got {name!r}")


def data_path() -> Path:
    """The ``pybullet_data`` folder (installed with pybullet, the ``render2`` extra)."""
    pybullet_data = require_package("pybullet_data", "render2")
    return Path(pybullet_data.getDataPath())


@dataclass(frozen=True)
class _Part:
    """The planner's view of an object's surface (``byogg.sim.approach.target_surface_samples``)."""

    mesh: _MeshView


@dataclass(frozen=True)
class _MeshView:
    vertices_m: F64
    faces: NDArray[np.int64]


@dataclass(frozen=True)
class BulletObjectModel:
    """A hand-sized catalogue object, in its object frame (bounding-box centre, z up when upright), metres.

    Attributes:
        name: catalogue name.
        category: coarse kind.
        vertices_m: (V, 3) mesh vertices.
        faces: (F, 3) triangle indices into ``vertices_m``.
        uv: (V, 2) texture coordinates of the mesh's own texture, or None (box-projected when drawn).
        texture_file: the mesh's own texture (absolute path) or None.
        smooth: shade with smooth normals.
        dims_m: (3,) bounding-box sides.
        grasp_aims_obj: (K, 3) aim points of reaches: the box centre, and two points along the long side
            of elongated objects.
        mass_kg: mass used while the objects settle.
        split: catalogue split written to the truth files (``"pybullet"``: none of these is in the MuJoCo world).
        ycb: YCB id (None: none of these is a YCB object).
        approach_elevation_deg: the planner's per-object approach elevation range (None: its defaults).
    """

    name: str
    category: str
    vertices_m: F64
    faces: NDArray[np.int64]
    uv: F64 | None
    texture_file: str | None
    smooth: bool
    dims_m: F64
    grasp_aims_obj: F64
    mass_kg: float = 0.2
    split: str = "pybullet"
    ycb: str | None = None
    approach_elevation_deg: tuple[float, float] | None = None
    parts: tuple = field(default=())

    @property
    def radius_xy_m(self) -> float:
        """Largest horizontal distance of a vertex from the object's z axis (upright), metres."""
        return float(np.linalg.norm(self.vertices_m[:, :2], axis=1).max())


@lru_cache(maxsize=64)
def load_object(name: str) -> BulletObjectModel:
    """Read, orient, scale and centre a catalogue object's mesh (cached per process).

    Raises:
        ConfigError: an unknown name.
        MissingDependencyError: pybullet or trimesh missing (the ``render2`` extra).
    """
    spec = spec_for(name)
    trimesh = require_package("trimesh", "render2")
    root = data_path()
    mesh = trimesh.load(str(root / spec.mesh), force="mesh", process=False)
    v = np.asarray(mesh.vertices, dtype=np.float64) * np.asarray(spec.scale)
    v = v @ rot_x(np.deg2rad(spec.upright_rx_deg)).T
    faces = np.asarray(mesh.faces, dtype=np.int64)
    used = v[np.unique(faces)]
    lo, hi = used.min(0), used.max(0)
    v = v - 0.5 * (lo + hi)
    ext = hi - lo
    if spec.size_m is not None:
        s = spec.size_m / float(ext.max())
        v, ext = v * s, ext * s
    if spec.category == "blob" and ext.max() > _BLOB_MAX_M:
        s = _BLOB_MAX_M / float(ext.max())
        v, ext = v * s, ext * s
    uv = None
    tex = None
    if spec.texture is not None:
        uv_src = getattr(mesh.visual, "uv", None)
        if uv_src is None or len(uv_src) != len(mesh.vertices):
            raise ConfigError(f"object {name}: {spec.mesh} has no texture coordinates for its texture")
        uv = np.asarray(uv_src, dtype=np.float64)[: len(v)]
        tex = str(root / spec.texture)
    long_axis = int(np.argmax(ext))
    aims = [np.zeros(3)]
    srt = np.sort(ext)
    if srt[2] > 1.6 * srt[1]:
        e = np.zeros(3)
        e[long_axis] = 0.3 * ext[long_axis]
        aims += [e, -e]
    view = _MeshView(vertices_m=v, faces=faces)
    return BulletObjectModel(name=name, category=spec.category, vertices_m=v, faces=faces, uv=uv, texture_file=tex,
                             smooth=spec.smooth, dims_m=ext, grasp_aims_obj=np.array(aims),
                             parts=(_Part(mesh=view),))
