"""Closed triangle meshes with texture coordinates, and the solids objects are built from.

Surfaces of revolution and superellipse lofts (:func:`revolve`), boxes (:func:`box_mesh`) and
tubes along a polyline (:func:`sweep`). Units: metres, object frame; faces are counter-clockwise
seen from outside (outward normals).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

__all__ = ["Mesh", "revolve", "box_mesh", "sweep", "split_path"]

F64 = NDArray[np.float64]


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


def split_path(path: F64, n_parts: int) -> list[F64]:
    """Split a polyline into ``n_parts`` consecutive pieces sharing their end points."""
    idx = np.linspace(0, len(path) - 1, n_parts + 1).round().astype(int)
    return [path[idx[i] : idx[i + 1] + 1] for i in range(n_parts)]
