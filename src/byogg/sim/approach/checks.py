"""Geometric checks of a reach in a settled scene: ray casts, clearance boxes, the hand's closing width, occlusion.

They draw no random numbers. Frames: MuJoCo world (z up); metres. ``scene`` is a settled
:class:`byogg.sim.scene.Scene` (``scene.ray`` casts a ray, ``scene.geom_label`` maps geoms to
object ids, ``scene.target`` is the target).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from byogg.sim.approach.config import ApproachConfig
from byogg.sim.approach.trajectory import UP, unit
from byogg.sim.mjspec import load_mujoco

__all__ = [
    "segments_free",
    "box_distance_m",
    "object_boxes_mj",
    "path_clearance_m",
    "closing_width_m",
    "target_surface_samples",
    "target_occlusion",
]

F64 = NDArray[np.float64]


def segments_free(scene, pts: F64, *, skip_last: int = 0, margin_m: float = 0.004) -> bool:
    """True when no scene surface lies on the polyline ``pts`` (ray casts between consecutive points)."""
    n = len(pts) - 1 - skip_last
    for i in range(n):
        d = pts[i + 1] - pts[i]
        L = float(np.linalg.norm(d))
        if L < 1e-6:
            continue
        dist, _ = scene.ray(pts[i], d)
        if dist < L + margin_m:
            return False
    return True


def box_distance_m(points_m: F64, T_mj_box: F64, half_extents_m: F64) -> F64:
    """Euclidean distance from points to a solid oriented box (0 inside).

    Args:
        points_m: (N, 3) points, MuJoCo world, metres.
        T_mj_box: (4, 4) pose of the box centre (box-to-world).
        half_extents_m: (3,) half side lengths along the box axes, metres.

    Returns:
        (N,) distances, metres.

    Example:
        >>> float(box_distance_m(np.array([[0.0, 0.0, 2.0]]), np.eye(4), np.array([1.0, 1.0, 1.0]))[0])
        1.0
    """
    q = (np.asarray(points_m, dtype=np.float64) - T_mj_box[:3, 3]) @ T_mj_box[:3, :3]
    return np.linalg.norm(np.maximum(np.abs(q) - np.asarray(half_extents_m, dtype=np.float64), 0.0), axis=-1)


def object_boxes_mj(scene, *, exclude_target: bool = True) -> list[tuple[int, F64, F64]]:
    """The objects' oriented bounding boxes -> ``[(object id, T_mj_box (4, 4), half extents (3,) m)]``.

    The box is the object's bounding box in its own frame (``ObjectModel.dims_m``, centred on the object
    origin), posed at the settled ``T_mj_obj``: it contains every part of the object.
    """
    return [(o.id, np.asarray(o.T_mj_obj, dtype=np.float64), 0.5 * np.asarray(o.model.dims_m, dtype=np.float64))
            for o in scene.objects if not (exclude_target and o.id == scene.target.id)]


def path_clearance_m(positions_m: F64, boxes: list[tuple[int, F64, F64]], contact_mj: F64,
                     final_approach_m: float) -> tuple[float, int]:
    """Least distance from the camera positions to the boxes, outside the final part of the reach.

    Args:
        positions_m: (N, 3) camera centres, MuJoCo world, metres.
        boxes: from :func:`object_boxes_mj`.
        contact_mj: (3,) the contact point on the target.
        final_approach_m: positions closer than this to ``contact_mj`` are left out.

    Returns:
        ``(distance in metres or inf, id of the nearest object or -1)``.
    """
    pos = np.asarray(positions_m, dtype=np.float64)
    pos = pos[np.linalg.norm(pos - contact_mj, axis=1) >= final_approach_m]
    best, best_id = float("inf"), -1
    if len(pos) == 0:
        return best, best_id
    for oid, T, half in boxes:
        d = float(box_distance_m(pos, T, half).min())
        if d < best:
            best, best_id = d, oid
    return best, best_id


def closing_width_m(scene, contact_mj: F64, approach_mj: F64, cfg: ApproachConfig) -> float:
    """Narrowest width the hand must open to close across the target at a contact point.

    For each of ``cfg.closing_angles`` directions ``b`` across the approach ``a``, and each depth
    ``d`` of ``cfg.closing_depths_m``, two rays cast from ``p +- closing_reach_m b`` towards the
    approach line through ``p = contact + d a`` measure the target's section along ``b``; ``b``
    is blocked if a ray meets anything but the target first, or a side lies less than 1 cm above
    the table top. Returns the least over unblocked ``b`` of the widest section (inf when every
    direction is blocked), metres.
    """
    a = unit(np.asarray(approach_mj, dtype=np.float64))
    e1 = unit(np.cross(a, UP)) if abs(a[2]) < 0.99 else np.array([1.0, 0.0, 0.0])
    e2 = np.cross(a, e1)
    R = cfg.closing_reach_m
    top = scene.table_top_z_m
    tid = scene.target.id
    best = np.inf
    for k in range(cfg.closing_angles):
        th = np.pi * k / cfg.closing_angles
        b = np.cos(th) * e1 + np.sin(th) * e2
        widest, ok, seen = 0.0, True, False
        for d in cfg.closing_depths_m:
            p = contact_mj + d * a
            d1, g1 = scene.ray(p + R * b, -b)
            d2, g2 = scene.ray(p - R * b, b)
            lab1 = scene.geom_label[g1] if g1 >= 0 else -1
            lab2 = scene.geom_label[g2] if g2 >= 0 else -1
            if (np.isfinite(d1) and d1 < R and lab1 != tid) or (np.isfinite(d2) and d2 < R and lab2 != tid):
                ok = False
                break
            if not (np.isfinite(d1) and np.isfinite(d2) and d1 < R and d2 < R):
                continue  # the section ends before this depth (or is off the line)
            s1, s2 = p + (R - d1) * b, p - (R - d2) * b
            if min(s1[2], s2[2]) < top + 0.01:
                ok = False
                break
            widest = max(widest, 2 * R - d1 - d2)
            seen = True
        if ok and seen:
            best = min(best, widest)
    return float(best)


def _radical_inverse_2(n: int) -> F64:
    """Van der Corput sequence in base 2: n well-spread numbers in [0, 1)."""
    out = np.zeros(n)
    i = np.arange(n)
    f = 0.5
    while i.any():
        out += f * (i & 1)
        i >>= 1
        f *= 0.5
    return out


def target_surface_samples(obj, n: int, *, inset_m: float = 0.002) -> F64:
    """(n, 3) points just under an object's surface, area-uniform and deterministic, MuJoCo world.

    Face centroids picked at quasi-random (van der Corput) positions of the cumulative face area,
    moved ``inset_m`` inwards along the face normal.
    """
    tri = np.concatenate([part.mesh.vertices_m[part.mesh.faces] for part in obj.model.parts])  # (F, 3, 3), object frame
    nrm = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    area = np.linalg.norm(nrm, axis=1)
    cdf = np.cumsum(area)
    u = (_radical_inverse_2(n) + 0.5 / n) % 1.0
    idx = np.minimum(np.searchsorted(cdf, u * cdf[-1]), len(tri) - 1)
    idx = np.where(area[idx] > 0, idx, int(np.argmax(area)))
    pts = tri[idx].mean(axis=1) - inset_m * nrm[idx] / area[idx, None]
    R, t = obj.T_mj_obj[:3, :3], obj.T_mj_obj[:3, 3]
    return pts @ R.T + t


def target_occlusion(scene, origins_m: F64, samples_m: F64) -> F64:
    """Fraction of target surface samples hidden behind something else, seen from each origin.

    A sample is hidden when the ray from the origin towards it first hits a surface that is not the target
    (another object, the table, the room) before reaching it.

    Args:
        scene: the scene (``scene.target`` is the target).
        origins_m: (M, 3) camera centres, MuJoCo world.
        samples_m: (S, 3) points on (just under) the target's surface, from :func:`target_surface_samples`.

    Returns:
        (M,) fractions in [0, 1].
    """
    mj = load_mujoco()
    S = len(samples_m)
    gid = np.empty(S, np.int32)
    dist = np.empty(S, np.float64)
    out = np.zeros(len(origins_m))
    tid = scene.target.id
    for k, o in enumerate(np.asarray(origins_m, dtype=np.float64)):
        vec = samples_m - o
        L = np.linalg.norm(vec, axis=1)
        u = np.ascontiguousarray(vec / L[:, None])
        mj.mj_multiRay(scene.model, scene.data, o, u.ravel(), None, 1, -1, gid, dist, None, S, float(L.max()) + 0.01)
        hit = (gid >= 0) & (dist >= 0) & (dist < L - 0.001)
        other = hit & (scene.geom_label[np.maximum(gid, 0)] != tid)
        out[k] = float(other.mean())
    return out
