"""Procedural YCB-like objects: triangle meshes with real dimensions and a catalogue.

Every object is a set of *parts*; each part is a closed triangle mesh with per-vertex
texture coordinates and a material *role* ("body", "cap", "label", ...). MuJoCo collides a
mesh geom as the convex hull of its vertices, so non-convex shapes (a mug handle, a banana,
a hammer) are split into nearly convex parts: the hulls then follow the visible surface
and objects rest on the table where they are drawn.

Object frame (canonical, "upright"): metres, z up, origin at the centre of the object's
axis-aligned bounding box; ``dims_m`` are the box extents along x, y, z. Elongated objects
that lie on a table (banana, tools, marker) are modelled lying, long axis along x.

Known / unknown split (as in the paper: the depth network's training data holds the
*known* objects; the *unknown* ones are never shown to it). The paper's five test objects:
known = mustard_bottle, baseball, mug; unknown = small_box (stock-cube box), spray_bottle.
The extra objects are split so that every category has members on both sides:

=========  ==============================================================  ==========================================================
category   known                                                           unknown
=========  ==============================================================  ==========================================================
bottle     mustard_bottle, water_bottle                                     spray_bottle, bleach_bottle
ball       baseball                                                         tennis_ball
mug/cup    mug, bowl                                                        glass
box        cracker_box, pudding_box, wood_block                             small_box, sugar_box, gelatin_box
can        soda_can, master_chef_can, potted_meat_can                       tomato_soup_can, chips_can
fruit      apple, lemon, banana                                             orange
tool       screwdriver                                                      hammer, marker
=========  ==============================================================  ==========================================================

Dimensions follow the YCB object set where an object has a YCB counterpart (rounded to the
millimetre); the others are typical of the real thing.
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from byogg.errors import ConfigError

__all__ = [
    "Mesh",
    "Part",
    "RestPose",
    "MaterialHint",
    "ObjectModel",
    "ObjectInfo",
    "CATALOGUE",
    "PAPER_OBJECTS",
    "N_PROCEDURAL",
    "OBJECT_SPLITS",
    "procedural_name",
    "object_names",
    "make_object",
    "revolve",
    "box_mesh",
    "sweep",
]

F64 = NDArray[np.float64]


# ----------------------------------------------------------------------------------------------------------
# meshes
# ----------------------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Mesh:
    """A closed triangle mesh.

    Attributes:
        vertices_m: (V, 3) float64, metres, object frame.
        faces: (F, 3) int32 vertex indices, counter-clockwise seen from outside.
        uv: (V, 2) float32 texture coordinates (repeat outside [0, 1]).
    """

    vertices_m: F64
    faces: NDArray[np.int32]
    uv: NDArray[np.float32]

    def transformed(self, R: F64 | None = None, t: F64 | None = None) -> Mesh:
        v = self.vertices_m
        if R is not None:
            v = v @ np.asarray(R, dtype=np.float64).T
        if t is not None:
            v = v + np.asarray(t, dtype=np.float64)
        return Mesh(vertices_m=v, faces=self.faces, uv=self.uv)


def _grid_faces(P: F64, rows: int, cols: int) -> NDArray[np.int32]:
    """Triangulate a (rows, cols) vertex grid (row-major), skipping degenerate triangles."""
    r, c = np.mgrid[0 : rows - 1, 0 : cols - 1]
    a = (r * cols + c).ravel()
    b = (r * cols + c + 1).ravel()
    cc = ((r + 1) * cols + c + 1).ravel()
    d = ((r + 1) * cols + c).ravel()
    tris = np.concatenate([np.stack([a, b, cc], 1), np.stack([a, cc, d], 1)])
    pts = P.reshape(-1, 3)
    e1 = pts[tris[:, 1]] - pts[tris[:, 0]]
    e2 = pts[tris[:, 2]] - pts[tris[:, 0]]
    area = np.linalg.norm(np.cross(e1, e2), axis=1)
    return tris[area > 1e-12].astype(np.int32)


def _superellipse(theta: F64, exponent: float) -> tuple[F64, F64]:
    c, s = np.cos(theta), np.sin(theta)
    e = 2.0 / exponent
    return np.sign(c) * np.abs(c) ** e, np.sign(s) * np.abs(s) ** e


def revolve(profile: F64, *, n_seg: int = 48, exponent: float = 2.0, offset_xy: F64 | None = None) -> Mesh:
    """A surface of revolution (or a loft of superellipses) about the z axis.

    Args:
        profile: (K, 2) ``[r, z]`` or (K, 3) ``[a, b, z]`` (half-widths along x and y), metres, traversing the
            boundary of the solid's cross-section (outer wall upwards, inner walls downwards). Put ``r = 0``
            points at both ends to close the surface at the axis.
        n_seg: segments around the axis.
        exponent: superellipse exponent (2 = ellipse, larger = boxier).
        offset_xy: optional (K, 2) centre of each section (for a nozzle leaning off the axis).

    Returns:
        A closed :class:`Mesh`; ``uv`` u runs around the axis, v along the profile (scaled to square texels).
    """
    prof = np.asarray(profile, dtype=np.float64)
    if prof.shape[1] == 2:
        prof = np.stack([prof[:, 0], prof[:, 0], prof[:, 1]], axis=1)
    k = len(prof)
    theta = np.linspace(0.0, 2.0 * np.pi, n_seg + 1)
    cx, sy = _superellipse(theta, exponent)
    a, b, z = prof[:, 0:1], prof[:, 1:2], prof[:, 2:3]
    X = a * cx[None, :]
    Y = b * sy[None, :]
    if offset_xy is not None:
        off = np.asarray(offset_xy, dtype=np.float64)
        X = X + off[:, 0:1]
        Y = Y + off[:, 1:2]
    Z = np.repeat(z, n_seg + 1, axis=1)
    P = np.stack([X, Y, Z], axis=-1)
    seg = np.linalg.norm(np.diff(prof[:, [0, 2]], axis=0), axis=1)
    arc = np.concatenate([[0.0], np.cumsum(seg)])
    circ = 2.0 * np.pi * max(float(prof[:, :2].max()), 1e-4)
    u = np.broadcast_to(theta[None, :] / (2 * np.pi), (k, n_seg + 1))
    v = np.broadcast_to((arc / circ)[:, None], (k, n_seg + 1))
    uv = np.stack([u, v], axis=-1).reshape(-1, 2).astype(np.float32)
    faces = _grid_faces(P, k, n_seg + 1)
    return Mesh(vertices_m=P.reshape(-1, 3), faces=faces, uv=uv)


def box_mesh(size_m: tuple[float, float, float], centre_m: tuple[float, float, float] = (0.0, 0.0, 0.0)) -> Mesh:
    """An axis-aligned box (full side lengths ``size_m``), 24 vertices so each face has its own uv."""
    sx, sy, sz = (0.5 * float(s) for s in size_m)
    scale = 2.0 * max(sx, sy, sz)
    verts, uvs, faces = [], [], []
    # (normal axis, sign) -> face corners in CCW order seen from outside
    for axis in range(3):
        for sign in (-1.0, 1.0):
            u_ax, v_ax = [(1, 2), (2, 0), (0, 1)][axis]
            n = np.zeros(3)
            n[axis] = sign
            half = np.array([sx, sy, sz])
            corners = []
            for cu, cv in ((-1, -1), (1, -1), (1, 1), (-1, 1)):
                p = np.zeros(3)
                p[axis] = sign * half[axis]
                p[u_ax] = cu * half[u_ax]
                p[v_ax] = cv * half[v_ax]
                corners.append(p)
            corners = np.array(corners)
            e1, e2 = corners[1] - corners[0], corners[2] - corners[0]
            if np.dot(np.cross(e1, e2), n) < 0:
                corners = corners[::-1]
            base = len(verts)
            for p in corners:
                verts.append(p + np.asarray(centre_m))
                uvs.append(((p[u_ax] + half[u_ax]) / scale, (p[v_ax] + half[v_ax]) / scale))
            faces += [[base, base + 1, base + 2], [base, base + 2, base + 3]]
    return Mesh(vertices_m=np.array(verts), faces=np.array(faces, np.int32), uv=np.array(uvs, np.float32))


def sweep(path_m: F64, radius_a: F64 | float, radius_b: F64 | float | None = None, *, n_seg: int = 16,
          exponent: float = 2.0, up: tuple[float, float, float] = (0.0, 0.0, 1.0)) -> Mesh:
    """A tube along a polyline, closed at both ends.

    Args:
        path_m: (K, 3) centre line, metres.
        radius_a: half-width of the cross-section along the "side" direction, scalar or (K,).
        radius_b: half-width along the "up" direction (defaults to ``radius_a``).
        n_seg: segments around the tube.
        exponent: superellipse exponent of the cross-section.
        up: a direction not parallel to the path, used to orient the cross-section.

    Returns:
        A closed :class:`Mesh`.
    """
    path = np.asarray(path_m, dtype=np.float64)
    k = len(path)
    ra = np.broadcast_to(np.asarray(radius_a, dtype=np.float64), (k,))
    rb = ra if radius_b is None else np.broadcast_to(np.asarray(radius_b, dtype=np.float64), (k,))
    tang = np.gradient(path, axis=0)
    tang /= np.linalg.norm(tang, axis=1, keepdims=True)
    upv = np.asarray(up, dtype=np.float64)
    side = np.cross(tang, upv)
    side /= np.maximum(np.linalg.norm(side, axis=1, keepdims=True), 1e-12)
    upn = np.cross(side, tang)
    theta = np.linspace(0.0, 2.0 * np.pi, n_seg + 1)
    cx, sy = _superellipse(theta, exponent)
    rings = path[:, None, :] + ra[:, None, None] * cx[None, :, None] * side[:, None, :] \
        + rb[:, None, None] * sy[None, :, None] * upn[:, None, :]
    # close the ends with collapsed rings at the end points
    P = np.concatenate([np.repeat(path[:1, None, :], n_seg + 1, 1), rings, np.repeat(path[-1:, None, :], n_seg + 1, 1)])
    seg = np.linalg.norm(np.diff(path, axis=0), axis=1)
    arc = np.concatenate([[0.0], np.cumsum(seg)])
    circ = 2.0 * np.pi * max(float(max(ra.max(), rb.max())), 1e-4)
    vrow = np.concatenate([[arc[0] / circ], arc / circ, [arc[-1] / circ]])
    u = np.broadcast_to(theta[None, :] / (2 * np.pi), (k + 2, n_seg + 1))
    v = np.broadcast_to(vrow[:, None], (k + 2, n_seg + 1))
    uv = np.stack([v, u], axis=-1).reshape(-1, 2).astype(np.float32)
    faces = _grid_faces(P, k + 2, n_seg + 1)
    # orientation: the grid winding is outward when (tangent x up) is the first ring direction; fix if needed
    mesh = Mesh(vertices_m=P.reshape(-1, 3), faces=faces, uv=uv)
    return _orient_outward(mesh)


def _signed_volume(m: Mesh) -> float:
    v = m.vertices_m
    f = m.faces
    return float(np.einsum("ij,ij->i", v[f[:, 0]], np.cross(v[f[:, 1]], v[f[:, 2]])).sum() / 6.0)


def _orient_outward(m: Mesh) -> Mesh:
    if _signed_volume(m) < 0:
        return Mesh(vertices_m=m.vertices_m, faces=m.faces[:, ::-1].copy(), uv=m.uv)
    return m


def _split_path(path: F64, n_parts: int) -> list[F64]:
    """Split a polyline into ``n_parts`` consecutive pieces sharing their end points."""
    idx = np.linspace(0, len(path) - 1, n_parts + 1).round().astype(int)
    return [path[idx[i] : idx[i + 1] + 1] for i in range(n_parts)]


# ----------------------------------------------------------------------------------------------------------
# objects
# ----------------------------------------------------------------------------------------------------------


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
        split: ``"known"`` or ``"unknown"`` (see the module docstring).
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


@dataclass(frozen=True)
class ObjectInfo:
    """A catalogue entry: how to build an object and what it is."""

    name: str
    category: str
    split: str
    builder: Callable[[], tuple[list[Part], dict[str, MaterialHint], list[RestPose], F64, float]] = field(repr=False)
    ycb: str = ""
    approach_elevation_deg: tuple[float, float] | None = None


_I3 = np.eye(3)


def _rx(deg: float) -> F64:
    a = np.deg2rad(deg)
    c, s = np.cos(a), np.sin(a)
    return np.array([[1, 0, 0], [0, c, -s], [0, s, c]])


def _ry(deg: float) -> F64:
    a = np.deg2rad(deg)
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])


UPRIGHT = RestPose("upright", _I3, 1.0)


def _side_poses(w: float = 1.0) -> list[RestPose]:
    return [RestPose("side_x", _rx(90.0), w), RestPose("side_y", _ry(90.0), w)]


def _all_faces(w: float = 1.0) -> list[RestPose]:
    return [UPRIGHT, RestPose("side_x", _rx(90.0), w), RestPose("side_y", _ry(90.0), w)]


def _random_rotations(n: int = 6) -> list[RestPose]:
    # fixed, spread orientations for balls (a ball rolls to rest whatever the orientation)
    rots = [_I3, _rx(90), _ry(90), _rx(45) @ _ry(30), _ry(120) @ _rx(-60), _rx(170) @ _ry(10)]
    return [RestPose(f"r{i}", r, 1.0) for i, r in enumerate(rots[:n])]


def _cyl_profile(r: float, h: float, *, bevel: float = 0.0, z0: float = 0.0) -> F64:
    if bevel <= 0:
        return np.array([[0, z0], [r, z0], [r, z0 + h], [0, z0 + h]], dtype=np.float64)
    b = bevel
    return np.array([[0, z0], [r - b, z0], [r, z0 + b], [r, z0 + h - b], [r - b, z0 + h], [0, z0 + h]], dtype=np.float64)


def _can(r: float, h: float) -> list[Part]:
    rim = 0.003
    prof = np.array([
        [0, 0.004], [r - 0.006, 0.004], [r - 0.004, 0.0], [r - 0.001, 0.0], [r, 0.006], [r, h - 0.008],
        [r - 0.001, h - 0.002], [r - 0.002, h], [r - 0.004, h], [r - 0.005, h - rim], [0, h - rim],
    ])
    return [Part(revolve(prof, n_seg=48), "body")]


def _sphere_profile(r: float, n: int = 20, z0: float = 0.0, squash: float = 1.0) -> F64:
    t = np.linspace(-np.pi / 2, np.pi / 2, n)
    return np.stack([r * np.cos(t), z0 + squash * r * (1 + np.sin(t))], axis=1)


# ---- the paper's five objects ----------------------------------------------------------------------------


def _mustard() -> tuple:
    # YCB 006_mustard_bottle: 58 x 95 x 190 mm, flattened body, shoulder, cap with slanted nozzle
    zs = np.array([0.0, 0.002, 0.02, 0.09, 0.13, 0.148, 0.158, 0.163])
    a = np.array([0.044, 0.0475, 0.0478, 0.0465, 0.044, 0.034, 0.022, 0.016])
    b = np.array([0.026, 0.029, 0.0292, 0.0285, 0.027, 0.022, 0.017, 0.0145])
    prof = np.concatenate([[[0, 0, 0.0]], np.stack([a, b, zs], 1), [[0, 0, 0.163]]])
    body = revolve(prof, n_seg=56, exponent=3.0)
    cap_prof = np.array([[0, 0.162], [0.0155, 0.162], [0.0155, 0.176], [0.011, 0.180], [0, 0.180]])
    cap = revolve(cap_prof, n_seg=32)
    noz_prof = np.array([[0, 0.179], [0.0065, 0.179], [0.004, 0.19], [0.0, 0.19]])
    nozzle = revolve(noz_prof, n_seg=16, offset_xy=np.array([[0.0, 0], [0.0, 0], [0.006, 0], [0.006, 0]]))
    parts = [Part(body, "body"), Part(cap, "cap"), Part(nozzle, "cap")]
    mats = {
        "body": MaterialHint(("label",), hue=0.14, sat=(0.8, 1.0), val=(0.8, 1.0), specular=(0.3, 0.6), shininess=(0.4, 0.8)),
        "cap": MaterialHint(("speckle",), hue=0.13, sat=(0.8, 1.0), val=(0.7, 0.95)),
    }
    rest = [UPRIGHT, RestPose("side_y", _ry(90.0), 0.3)]
    aims = np.array([[0, 0, 0.07], [0, 0, 0.09], [0, 0, 0.11]])
    return parts, mats, rest, aims, 0.43


def _baseball() -> tuple:
    r = 0.0365  # YCB 055_baseball: 73 mm
    ball = revolve(_sphere_profile(r, 24), n_seg=48)
    mats = {"body": MaterialHint(("ball",), hue=0.1, sat=(0.0, 0.12), val=(0.8, 0.95), specular=(0.05, 0.2))}
    aims = np.array([[0, 0, r]])
    return [Part(ball, "body")], mats, _random_rotations(), aims, 0.148


def _mug() -> tuple:
    # YCB 025_mug: body ~80 mm diameter x 82 mm, handle -> 117 mm overall
    r, h, wall, bottom = 0.040, 0.082, 0.004, 0.006
    prof = np.array([
        [0, 0.0], [r - 0.004, 0.0], [r - 0.001, 0.002], [r, 0.006], [r, h - 0.001], [r - 0.001, h],
        [r - wall + 0.001, h], [r - wall, h - 0.001], [r - wall, bottom + 0.004], [r - wall - 0.004, bottom], [0, bottom],
    ])
    body = revolve(prof, n_seg=56)
    # handle: a C-shaped elliptic tube in the x-z plane, split in 4 nearly convex pieces
    # a "D" whose ends leave the wall horizontally, so the tube's end caps stay inside the wall
    t = np.linspace(-np.pi / 2, np.pi / 2, 25)
    hx, hz, zc = 0.031, 0.026, 0.043
    path = np.stack([r - 0.0015 + hx * np.sqrt(np.clip(np.cos(t), 0, 1)), np.zeros_like(t), zc + hz * np.sin(t)], axis=1)
    pieces = [sweep(p, 0.0045, 0.007, n_seg=14, up=(0, 1, 0)) for p in _split_path(path, 4)]
    parts = [Part(body, "body")] + [Part(p, "body") for p in pieces]
    mats = {"body": MaterialHint(("speckle", "label", "marble"), hue=0.0, sat=(0.6, 0.95), val=(0.5, 0.9),
                                 specular=(0.4, 0.8), shininess=(0.5, 0.9))}
    rest = [UPRIGHT]
    aims = np.array([[0, 0, 0.045], [0, 0, 0.035]])
    return parts, mats, rest, aims, 0.12


def _small_box() -> tuple:
    # a stock-cube box (unknown object of the paper): 62 x 36 x 50 mm
    box = box_mesh((0.062, 0.036, 0.050), (0, 0, 0.025))
    mats = {"body": MaterialHint(("label",), hue=0.02, sat=(0.7, 1.0), val=(0.6, 0.95), texrepeat=1.0)}
    aims = np.array([[0, 0, 0.025]])
    return [Part(box, "body")], mats, _all_faces(0.5), aims, 0.09


def _spray() -> tuple:
    # an orange spray bottle (unknown object of the paper): body 85 x 55, 250 mm tall with trigger head
    zs = np.array([0.0, 0.003, 0.03, 0.09, 0.15, 0.172, 0.185])
    a = np.array([0.039, 0.0425, 0.043, 0.040, 0.042, 0.030, 0.016])
    b = np.array([0.025, 0.0275, 0.028, 0.026, 0.027, 0.021, 0.015])
    body = revolve(np.concatenate([[[0, 0, 0.0]], np.stack([a, b, zs], 1), [[0, 0, 0.185]]]), n_seg=56, exponent=2.6)
    neck = revolve(_cyl_profile(0.0145, 0.02, z0=0.184, bevel=0.001), n_seg=28)
    head = box_mesh((0.075, 0.032, 0.045), (0.012, 0, 0.2265))
    nozzle = revolve(_cyl_profile(0.007, 0.012, z0=0.0), n_seg=16).transformed(_ry(90.0), np.array([0.049, 0, 0.235]))
    trigger = box_mesh((0.012, 0.020, 0.042), (0.036, 0, 0.190))
    parts = [Part(body, "body"), Part(neck, "cap"), Part(head, "cap"), Part(nozzle, "cap"), Part(trigger, "cap")]
    mats = {
        "body": MaterialHint(("label", "speckle"), hue=0.07, sat=(0.8, 1.0), val=(0.8, 1.0), specular=(0.3, 0.6)),
        "cap": MaterialHint(("speckle",), hue=0.0, sat=(0.0, 0.2), val=(0.85, 1.0)),
    }
    rest = [UPRIGHT]
    aims = np.array([[0, 0, 0.07], [0, 0, 0.1], [0, 0, 0.13]])
    return parts, mats, rest, aims, 0.35


# ---- extras ---------------------------------------------------------------------------------------------


def _can_obj(r: float, h: float, hue: float | None, mass: float) -> Callable[[], tuple]:
    def build() -> tuple:
        mats = {"body": MaterialHint(("label",), hue=hue, specular=(0.4, 0.9), shininess=(0.5, 0.9))}
        return _can(r, h), mats, [UPRIGHT] + _side_poses(0.25), np.array([[0, 0, 0.5 * h]]), mass
    return build


def _box_obj(size: tuple[float, float, float], hue: float | None, mass: float, kinds: tuple[str, ...] = ("label",),
             upright_w: float = 1.0) -> Callable[[], tuple]:
    def build() -> tuple:
        mats = {"body": MaterialHint(kinds, hue=hue)}
        rest = [RestPose("upright", _I3, upright_w), RestPose("side_x", _rx(90.0), 1.0), RestPose("side_y", _ry(90.0), 1.0)]
        return [Part(box_mesh(size, (0, 0, size[2] / 2)), "body")], mats, rest, np.array([[0, 0, size[2] / 2]]), mass
    return build


def _chips_can() -> tuple:
    # YCB 001_chips_can: 75 x 250 mm
    r, h = 0.0375, 0.25
    body = revolve(_cyl_profile(r, h - 0.012, bevel=0.002), n_seg=48)
    lid = revolve(_cyl_profile(r + 0.001, 0.013, z0=h - 0.013, bevel=0.002), n_seg=48)
    mats = {"body": MaterialHint(("label",), hue=0.0), "cap": MaterialHint(("speckle",), hue=None, val=(0.3, 0.9))}
    return [Part(body, "body"), Part(lid, "cap")], mats, [UPRIGHT] + _side_poses(0.3), np.array([[0, 0, 0.12]]), 0.2


def _bottle(r: float, h_body: float, r_neck: float, h_neck: float, hue: float | None, mass: float,
            exponent: float = 2.0, b_ratio: float = 1.0, kinds: tuple[str, ...] = ("label",)) -> Callable[[], tuple]:
    def build() -> tuple:
        rb = r * b_ratio
        body_prof = np.array([[0, 0, 0], [r - 0.004, rb - 0.004, 0.0], [r, rb, 0.005], [r, rb, h_body]])
        shoulder = np.array([[r, rb, h_body], [0.7 * r + 0.3 * r_neck, 0.7 * rb + 0.3 * r_neck, h_body + 0.6 * h_neck],
                             [r_neck, r_neck, h_body + h_neck]])
        prof = np.concatenate([body_prof, [[0, 0, h_body]]])
        body = revolve(prof, n_seg=48, exponent=exponent)
        sh = revolve(np.concatenate([[[0, 0, h_body]], shoulder, [[0, 0, h_body + h_neck]]]), n_seg=48, exponent=exponent)
        cap_h = 0.02
        cap = revolve(_cyl_profile(r_neck + 0.0015, cap_h, z0=h_body + h_neck - 0.001, bevel=0.0015), n_seg=32)
        mats = {"body": MaterialHint(kinds, hue=hue, specular=(0.3, 0.8), shininess=(0.4, 0.9)),
                "cap": MaterialHint(("speckle",), hue=None)}
        parts = [Part(body, "body"), Part(sh, "body"), Part(cap, "cap")]
        aims = np.array([[0, 0, 0.45 * h_body], [0, 0, 0.65 * h_body]])
        return parts, mats, [UPRIGHT, RestPose("side_y", _ry(90.0), 0.3)], aims, mass
    return build


def _glass() -> tuple:
    rb, rt, h, wall = 0.030, 0.040, 0.11, 0.0025
    prof = np.array([[0, 0], [rb, 0], [rt, h], [rt - wall, h], [rb - wall, 0.008], [0, 0.008]])
    mats = {"body": MaterialHint(("speckle", "fabric", "label"), hue=None, specular=(0.5, 0.9), shininess=(0.7, 1.0))}
    return [Part(revolve(prof, n_seg=48), "body")], mats, [UPRIGHT], np.array([[0, 0, 0.06]]), 0.2


def _bowl() -> tuple:
    # YCB 024_bowl: 159 x 53 mm
    t = np.linspace(0, 1, 10)
    r_out = 0.035 + 0.0445 * np.sin(t * np.pi / 2) ** 0.8
    z_out = 0.053 * (1 - np.cos(t * np.pi / 2))
    outer = np.stack([r_out, z_out], 1)
    outer = np.concatenate([[[0, 0]], outer])
    inner = outer[1:][::-1].copy()
    inner[:, 0] -= 0.003
    inner[:, 1] += 0.003
    prof = np.concatenate([outer, inner, [[0, 0.003]]])
    mats = {"body": MaterialHint(("speckle", "marble"), hue=None, specular=(0.3, 0.8))}
    return [Part(revolve(prof, n_seg=56), "body")], mats, [UPRIGHT], np.array([[0.06, 0, 0.04]]), 0.15


def _ball(r: float, hue: float | None, kinds: tuple[str, ...], mass: float, squash: float = 1.0) -> Callable[[], tuple]:
    def build() -> tuple:
        mesh = revolve(_sphere_profile(r, 22, squash=squash), n_seg=44)
        mats = {"body": MaterialHint(kinds, hue=hue, sat=(0.5, 0.95), val=(0.5, 0.95), specular=(0.05, 0.4))}
        return [Part(mesh, "body")], mats, _random_rotations() if squash == 1.0 else [UPRIGHT], np.array([[0, 0, squash * r]]), mass
    return build


def _apple() -> tuple:
    t = np.linspace(0, 1, 22)
    r = 0.039 * np.sin(np.pi * t) ** 0.8 * (1 - 0.12 * t)
    z = 0.072 * t - 0.006 * np.sin(np.pi * t) ** 8
    prof = np.stack([r, z], 1)
    prof[0] = [0, 0.004]
    prof[-1] = [0, 0.066]
    body = revolve(prof, n_seg=40)
    stem = revolve(_cyl_profile(0.002, 0.014, z0=0.062), n_seg=8)
    mats = {"body": MaterialHint(("speckle",), hue=0.0, sat=(0.6, 0.95), val=(0.45, 0.85)),
            "cap": MaterialHint(("wood",), hue=0.08)}
    return [Part(body, "body"), Part(stem, "cap")], mats, [UPRIGHT], np.array([[0, 0, 0.035]]), 0.17


def _lemon() -> tuple:
    t = np.linspace(0, 1, 22)
    r = 0.027 * np.sin(np.pi * t) ** 0.7
    z = 0.068 * t
    prof = np.stack([r, z], 1)
    mesh = revolve(prof, n_seg=36).transformed(_ry(90.0), np.array([-0.034, 0, 0.027]))
    mats = {"body": MaterialHint(("speckle",), hue=0.15, sat=(0.7, 1.0), val=(0.8, 1.0))}
    return [Part(mesh, "body")], mats, [UPRIGHT], np.array([[0, 0, 0.027]]), 0.1


def _banana() -> tuple:
    # YCB 011_banana: ~190 mm long, 36 mm thick; lying, curved in the x-y plane
    t = np.linspace(-1, 1, 31)
    R = 0.16
    ang = t * 0.62
    path = np.stack([R * np.sin(ang), R * (1 - np.cos(ang)), np.full_like(t, 0.0)], axis=1)
    rad = 0.017 * np.clip(np.cos(t * np.pi / 2) ** 0.4, 0.25, 1.0)
    rad[-3:] = [0.007, 0.006, 0.005]
    pieces = []
    for idx in np.array_split(np.arange(len(t)), 5):
        lo, hi = idx[0], min(idx[-1] + 1, len(t) - 1)
        sl = slice(lo, hi + 1)
        pieces.append(sweep(path[sl], rad[sl], rad[sl] * 0.9, n_seg=10, exponent=1.6, up=(0, 0, 1)))
    z_lift = float(-min(p.vertices_m[:, 2].min() for p in pieces))
    pieces = [p.transformed(t=np.array([0, 0, z_lift])) for p in pieces]
    mats = {"body": MaterialHint(("speckle",), hue=0.14, sat=(0.7, 1.0), val=(0.75, 1.0))}
    return [Part(p, "body") for p in pieces], mats, [UPRIGHT], np.array([[0.0, 0.0, z_lift]]), 0.12


def _hammer() -> tuple:
    L, r = 0.24, 0.012
    handle = revolve(_cyl_profile(r, L, bevel=0.003), n_seg=20, exponent=2.5).transformed(_ry(90.0), np.array([-L / 2, 0, 0.0]))
    head = box_mesh((0.026, 0.10, 0.026), (L / 2 - 0.01, 0.015, 0.0))
    parts = [Part(handle, "body"), Part(head, "cap")]
    z_lift = float(-min(p.mesh.vertices_m[:, 2].min() for p in parts))
    parts = [Part(p.mesh.transformed(t=np.array([0, 0, z_lift])), p.role) for p in parts]
    mats = {"body": MaterialHint(("wood",), hue=0.08), "cap": MaterialHint(("speckle", "marble"), hue=None, sat=(0, 0.2),
                                                                                val=(0.3, 0.7), specular=(0.6, 1.0))}
    return parts, mats, [UPRIGHT], np.array([[-0.04, 0, z_lift]]), 0.6


def _screwdriver() -> tuple:
    handle = revolve(_cyl_profile(0.015, 0.10, bevel=0.004), n_seg=24, exponent=4.0).transformed(_ry(90.0), np.array([-0.1, 0, 0.0]))
    shaft = revolve(_cyl_profile(0.003, 0.10), n_seg=12).transformed(_ry(90.0), np.array([0.0, 0, 0.0]))
    parts = [Part(handle, "body"), Part(shaft, "cap")]
    mats = {"body": MaterialHint(("speckle", "label"), hue=None), "cap": MaterialHint(("speckle",), sat=(0, 0.1), val=(0.6, 0.9),
                                                                                    specular=(0.7, 1.0))}
    # it rests on its handle (the centre of mass is there); the thin shaft stays clear of the table
    z_lift = 0.015
    parts = [Part(p.mesh.transformed(t=np.array([0, 0, z_lift])), p.role) for p in parts]
    return parts, mats, [UPRIGHT], np.array([[-0.05, 0, z_lift]]), 0.15


def _marker() -> tuple:
    # YCB 040_large_marker: 18 x 121 mm
    body = revolve(_cyl_profile(0.009, 0.09, bevel=0.001), n_seg=24).transformed(_ry(90.0), np.array([-0.06, 0, 0.0]))
    cap = revolve(_cyl_profile(0.0095, 0.031, bevel=0.003), n_seg=24).transformed(_ry(90.0), np.array([0.029, 0, 0.0]))
    parts = [Part(body, "body"), Part(cap, "cap")]
    parts = [Part(p.mesh.transformed(t=np.array([0, 0, 0.0095])), p.role) for p in parts]
    mats = {"body": MaterialHint(("label",), sat=(0, 0.15), val=(0.85, 1.0)), "cap": MaterialHint(("speckle",), hue=None)}
    return parts, mats, [UPRIGHT], np.array([[0.0, 0, 0.0095]]), 0.016


CATALOGUE: dict[str, ObjectInfo] = {
    info.name: info
    for info in [
        # the paper's five test objects
        ObjectInfo("mustard_bottle", "bottle", "known", _mustard, "006_mustard_bottle"),
        ObjectInfo("baseball", "ball", "known", _baseball, "055_baseball"),
        ObjectInfo("mug", "mug", "known", _mug, "025_mug", (0.0, 25.0)),
        ObjectInfo("small_box", "box", "unknown", _small_box, ""),
        ObjectInfo("spray_bottle", "bottle", "unknown", _spray, ""),
        # known extras
        ObjectInfo("water_bottle", "bottle", "known", _bottle(0.033, 0.15, 0.014, 0.045, 0.58, 0.35), ""),
        ObjectInfo("bowl", "mug", "known", _bowl, "024_bowl", (10.0, 35.0)),
        ObjectInfo("cracker_box", "box", "known", _box_obj((0.158, 0.060, 0.210), 0.0, 0.41, upright_w=0.5), "003_cracker_box"),
        ObjectInfo("pudding_box", "box", "known", _box_obj((0.110, 0.089, 0.035), 0.08, 0.19, upright_w=2.0), "008_pudding_box"),
        ObjectInfo("wood_block", "box", "known", _box_obj((0.085, 0.085, 0.200), 0.08, 0.73, kinds=("wood",)), "036_wood_block"),
        ObjectInfo("soda_can", "can", "known", _can_obj(0.033, 0.122, None, 0.35), ""),
        ObjectInfo("master_chef_can", "can", "known", _can_obj(0.051, 0.14, 0.6, 0.41), "002_master_chef_can"),
        ObjectInfo("potted_meat_can", "can", "known",
                   _box_obj((0.097, 0.050, 0.083), 0.6, 0.37, kinds=("label",)), "010_potted_meat_can"),
        ObjectInfo("apple", "fruit", "known", _apple, "013_apple"),
        ObjectInfo("lemon", "fruit", "known", _lemon, "014_lemon"),
        ObjectInfo("banana", "fruit", "known", _banana, "011_banana"),
        ObjectInfo("screwdriver", "tool", "known", _screwdriver, "043_phillips_screwdriver"),
        # unknown extras
        ObjectInfo("bleach_bottle", "bottle", "unknown",
                   _bottle(0.049, 0.19, 0.016, 0.04, None, 0.5, exponent=3.0, b_ratio=0.66), "021_bleach_cleanser"),
        ObjectInfo("tennis_ball", "ball", "unknown", _ball(0.033, 0.2, ("ball", "speckle"), 0.058), "056_tennis_ball"),
        ObjectInfo("glass", "glass", "unknown", _glass, "", (0.0, 25.0)),
        ObjectInfo("sugar_box", "box", "unknown", _box_obj((0.089, 0.038, 0.175), 0.15, 0.51, upright_w=0.5), "004_sugar_box"),
        ObjectInfo("gelatin_box", "box", "unknown", _box_obj((0.085, 0.073, 0.028), 0.95, 0.1, upright_w=2.0), "009_gelatin_box"),
        ObjectInfo("tomato_soup_can", "can", "unknown", _can_obj(0.033, 0.101, 0.0, 0.35), "005_tomato_soup_can"),
        ObjectInfo("chips_can", "can", "unknown", _chips_can, "001_chips_can"),
        ObjectInfo("orange", "fruit", "unknown", _ball(0.036, 0.08, ("speckle",), 0.14, squash=0.93), "017_orange"),
        ObjectInfo("hammer", "tool", "unknown", _hammer, "048_hammer"),
        ObjectInfo("marker", "tool", "unknown", _marker, "040_large_marker"),
    ]
}

PAPER_OBJECTS = ("mustard_bottle", "baseball", "mug", "small_box", "spray_bottle")

# ---- procedural objects (depth training only) -----------------------------------------------------------
#
# Random boxes, cylinders, bottles and balls of random size, proportions and paint, never in the test split:
# more shapes and sizes for the depth network to learn from, so that it cannot rely on the few sizes of the
# known objects (the unseen test objects are boxes, bottles, cans and balls of other sizes). Each is built
# from its index alone (``procedural_017`` is always the same object). They are not in :data:`CATALOGUE`
# (its splits, the scenes' default draws and the trials stay as they were); ``object_names("procedural")``
# and ``"known+procedural"`` name them.

N_PROCEDURAL = 64
_PROCEDURAL_PREFIX = "procedural_"
_PROCEDURAL_KINDS = ("box", "can", "bottle", "ball")


def procedural_name(index: int) -> str:
    """Name of procedural object ``index`` (0 <= index < :data:`N_PROCEDURAL`)."""
    if not 0 <= int(index) < N_PROCEDURAL:
        raise ConfigError(f"procedural object: expected an index in [0, {N_PROCEDURAL}), got {index!r}")
    return f"{_PROCEDURAL_PREFIX}{int(index):03d}"


def _procedural_info(name: str) -> ObjectInfo | None:
    if not name.startswith(_PROCEDURAL_PREFIX) or not name[len(_PROCEDURAL_PREFIX) :].isdigit():
        return None
    i = int(name[len(_PROCEDURAL_PREFIX) :])
    if i >= N_PROCEDURAL or name != procedural_name(i):
        return None
    rng = np.random.default_rng(np.random.SeedSequence([0x0B1EC7, i]))
    kind = _PROCEDURAL_KINDS[i % len(_PROCEDURAL_KINDS)]
    paint = tuple(rng.choice(("label", "speckle", "wood", "fabric", "plaster"), size=2, replace=False).tolist())
    hue = None if rng.random() < 0.5 else float(rng.random())
    if kind == "box":
        size = tuple(float(v) for v in rng.uniform(0.02, 0.20, 3))
        mass = 600.0 * size[0] * size[1] * size[2] + 0.02
        build = _box_obj(size, hue, mass, kinds=paint, upright_w=float(rng.uniform(0.5, 2.0)))
    elif kind == "can":
        r, h = float(rng.uniform(0.015, 0.06)), float(rng.uniform(0.03, 0.25))
        build = _can_obj(r, h, hue, 500.0 * np.pi * r * r * h + 0.02)
    elif kind == "bottle":
        r = float(rng.uniform(0.02, 0.055))
        h_body = float(rng.uniform(0.06, 0.20))
        r_neck = float(rng.uniform(0.008, 0.5 * r))
        build = _bottle(
            r, h_body, r_neck, float(rng.uniform(0.02, 0.06)), hue, 400.0 * np.pi * r * r * h_body + 0.02,
            exponent=float(rng.choice((2.0, 2.0, 3.0))), b_ratio=float(rng.uniform(0.6, 1.0)), kinds=paint,
        )
    else:
        r = float(rng.uniform(0.02, 0.08))
        build = _ball(r, hue, paint, 300.0 * r**3 + 0.01, squash=float(rng.choice((1.0, rng.uniform(0.7, 1.0)))))
    return ObjectInfo(name, kind, "procedural", build)


OBJECT_SPLITS = ("known", "unknown", "paper", "all", "procedural", "known+procedural")


def object_names(split: str = "all") -> tuple[str, ...]:
    """Object names of a split: ``"known"``, ``"unknown"``, ``"paper"`` (the five test objects), ``"all"`` (the
    catalogue), ``"procedural"`` (the random training shapes) or ``"known+procedural"``.

    Raises:
        ConfigError: unknown split.
    """
    if split == "all":
        return tuple(CATALOGUE)
    if split == "paper":
        return PAPER_OBJECTS
    if split in ("known", "unknown"):
        return tuple(n for n, i in CATALOGUE.items() if i.split == split)
    if split == "procedural":
        return tuple(procedural_name(i) for i in range(N_PROCEDURAL))
    if split == "known+procedural":
        return object_names("known") + object_names("procedural")
    raise ConfigError(f"split: expected one of {', '.join(repr(v) for v in OBJECT_SPLITS)}, got {split!r}")


@functools.lru_cache(maxsize=64)
def make_object(name: str) -> ObjectModel:
    """Build the catalogue object ``name`` (cached; the result is immutable).

    Raises:
        ConfigError: ``name`` is not in :data:`CATALOGUE` (the message lists the names).
    """
    info = CATALOGUE.get(name) or _procedural_info(name)
    if info is None:
        raise ConfigError(
            f"object: expected one of {sorted(CATALOGUE)} or procedural_000..{procedural_name(N_PROCEDURAL - 1)},"
            f" got {name!r}"
        )
    parts, mats, rest, aims, mass = info.builder()
    allv = np.concatenate([p.mesh.vertices_m for p in parts])
    lo, hi = allv.min(0), allv.max(0)
    centre = 0.5 * (lo + hi)
    parts = tuple(Part(p.mesh.transformed(t=-centre), p.role) for p in parts)
    for p in parts:
        p.mesh.vertices_m.flags.writeable = False
    aims = np.asarray(aims, dtype=np.float64) - centre
    return ObjectModel(
        name=name,
        category=info.category,
        split=info.split,
        parts=parts,
        materials=dict(mats),
        dims_m=hi - lo,
        rest_poses=tuple(rest),
        grasp_aims_obj=aims,
        mass_kg=float(mass),
        ycb=info.ycb,
        approach_elevation_deg=info.approach_elevation_deg,
    )
