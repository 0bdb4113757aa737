"""Per-frame statistics of the sweep's entries: what the points of a contact say about it.

The entries of the frames are flat arrays (``fr``: frame of each entry, ``pt``: its point,
``x, y, z``: its coordinates in the frame ``[b, a x b, a]``) and a mask selects a contact's
points; each function reduces them to one value per frame (``n_f`` frames). Angles in radians.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

__all__ = [
    "cone_angle",
    "contact_stats",
    "depth_extent",
    "mean_of",
    "normal_agreement",
    "partial_tilt",
    "silhouette_angle",
    "vertex_slopes",
]


def silhouette_angle(
    ext: NDArray[np.float64], yc: NDArray[np.float64], tol: float = 0.0
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Angle between a jaw's silhouette across the pad and the pad (0 = parallel to the pad).

    Args:
        ext: (F, nb) extreme coordinate along ``b`` per bin across the pad (inf where empty).
        yc: (nb,) bin centres across the pad.

    The angle is the larger of ``atan(|slope|)`` of the least-squares line through the occupied
    bins (a tilted face) and the *peak angle*: how steeply the silhouette falls away on both
    sides of its highest bin (a vertex or an edge across the pad, e.g. a box squeezed along its
    diagonal, where a straight-line fit sees no slope).

    Returns:
        ``(angle (F,), coverage (F,))``: the angle (inf with fewer than two occupied bins) and
        the fraction of occupied bins.
    """
    m = np.isfinite(ext)
    cnt = m.sum(axis=1)
    w = m.astype(np.float64)
    e = np.where(m, ext, 0.0)
    sw = np.maximum(cnt, 1)
    ym = (w * yc).sum(axis=1) / sw
    xm = e.sum(axis=1) / sw
    dy = (yc[None, :] - ym[:, None]) * w
    sxy = (dy * (e - xm[:, None]) * w).sum(axis=1)
    syy = (dy * dy).sum(axis=1)
    slope = sxy / np.maximum(syy, 1e-12)
    # peak angle: for every bin, the fall from the highest bin per unit of lateral distance
    n_b = ext.shape[1]
    p = np.argmax(np.where(m, ext, -np.inf), axis=1)
    rows = np.arange(ext.shape[0])
    drop = ext[rows, p][:, None] - ext  # >= 0 where occupied, inf where empty
    dist = np.abs(yc[None, :] - yc[p][:, None])
    drop = np.maximum(np.where(m, drop, 0.0) - tol, 0.0)
    fall = np.where(m & (dist > 0), np.arctan2(drop, np.maximum(dist, 1e-12)), 0.0)
    left = np.where(np.arange(n_b)[None, :] < p[:, None], fall, 0.0).max(axis=1)
    right = np.where(np.arange(n_b)[None, :] > p[:, None], fall, 0.0).max(axis=1)
    ang = np.maximum(np.arctan(np.abs(slope)), np.minimum(left, right))
    # ... and the least-squares slopes from the highest bin outward, on each side (noise averages
    # out over the bins; a vertex rises toward its peak from both sides)
    idx = np.arange(n_b)[None, :]
    sides = []
    for side in (idx <= p[:, None], idx >= p[:, None]):
        ws = (m & side).astype(np.float64)
        cs = ws.sum(axis=1)
        ys = (ws * yc).sum(axis=1) / np.maximum(cs, 1)
        xs = (ws * e).sum(axis=1) / np.maximum(cs, 1)
        d = (yc[None, :] - ys[:, None]) * ws
        sides.append(
            np.where(
                cs >= 2, (d * (e - xs[:, None])).sum(axis=1) / np.maximum((d * d).sum(axis=1), 1e-12), 0.0
            )
        )
    s_l, s_r = sides[0], -sides[1]  # both positive for a vertex
    half = 0.5 * (yc[-1] - yc[0])
    vertex = (s_l > 0) & (s_r > 0) & (np.minimum(s_l, s_r) * half > 0.5 * tol)
    ang = np.maximum(ang, np.where(vertex, np.arctan(np.minimum(s_l, s_r)), 0.0))
    ang = np.where(cnt >= 2, ang, np.inf)
    return ang, cnt / n_b


def contact_stats(
    normals: NDArray[np.float64],
    b_f: NDArray[np.float64],
    a_f: NDArray[np.float64],
    ray_f: NDArray[np.float64],
    pt: NDArray[np.int64],
    fr: NDArray[np.int64],
    z: NDArray[np.float64],
    mask: NDArray[np.bool_],
    n_f: int,
) -> tuple[NDArray[np.float64], ...]:
    """Per frame, over the masked entries (the points of one contact).

    Returns:
        ``(mean n . b, mean -n . a, mean -n . ray, deepest z, shallowest z)``, each (F,): how
        well the normals align with the closing direction, how much the surface faces the
        approaching gripper and the camera, and the depth range of the contact's points along
        ``a`` (0, 0, 0, -inf and inf without points).
    """
    f = fr[mask]
    n = normals[pt[mask]]
    cb = np.einsum("ei,ei->e", n, b_f[f])
    ca = -np.einsum("ei,ei->e", n, a_f[f])
    cr = -np.einsum("ei,ei->e", n, ray_f[f])
    c = np.maximum(np.bincount(f, minlength=n_f), 1)
    reach = np.full(n_f, -np.inf)
    np.maximum.at(reach, f, z[mask])

    def mean(w: NDArray[np.float64]) -> NDArray[np.float64]:
        return np.bincount(f, weights=w, minlength=n_f) / c

    top = np.full(n_f, np.inf)
    np.minimum.at(top, f, z[mask])
    return mean(cb), mean(ca), mean(cr), reach, top


def vertex_slopes(ext: NDArray[np.float64], yc: NDArray[np.float64], tol: float) -> NDArray[np.float64]:
    """Vertex angle of per-bin extremes ``ext`` (F, nb) (-inf: empty); see :func:`byogg.grasp.antipodal.collisions.jaw_vertices`."""
    m = np.isfinite(ext)
    n_b = ext.shape[1]
    p = np.argmax(np.where(m, ext, -np.inf), axis=1)
    idx = np.arange(n_b)[None, :]
    e = np.where(m, ext, 0.0)
    slopes, counts = [], []
    for side in (idx <= p[:, None], idx >= p[:, None]):
        w = (m & side).astype(np.float64)
        cnt = w.sum(axis=1)
        ym = (w * yc).sum(axis=1) / np.maximum(cnt, 1)
        xm = (w * e).sum(axis=1) / np.maximum(cnt, 1)
        d = (yc[None, :] - ym[:, None]) * w
        slopes.append((d * (e - xm[:, None])).sum(axis=1) / np.maximum((d * d).sum(axis=1), 1e-12))
        counts.append(cnt)
    s_l, s_r = slopes[0], -slopes[1]
    half = 0.5 * (yc[-1] - yc[0])
    vertex = (counts[0] >= 3) & (counts[1] >= 3) & (s_l > 0) & (s_r > 0) & (np.minimum(s_l, s_r) * half > tol)
    return np.where(vertex, np.arctan(np.minimum(s_l, s_r)), 0.0)


def partial_tilt(
    x: NDArray[np.float64],
    y: NDArray[np.float64],
    z: NDArray[np.float64],
    fr: NDArray[np.int64],
    mask: NDArray[np.bool_],
    n_f: int,
    min_count: int = 5,
) -> NDArray[np.float64]:
    """Per frame, ``atan(|s_y|)`` of the least-squares plane ``x = c + s_y y + s_z z`` of the masked entries (0 if ill-posed)."""
    f = fr[mask]
    X = np.stack([x[mask], y[mask], z[mask]], axis=1)
    cnt = np.bincount(f, minlength=n_f).astype(np.float64)
    c = np.maximum(cnt, 1.0)
    mu = np.stack([np.bincount(f, weights=X[:, i], minlength=n_f) for i in range(3)], axis=1) / c[:, None]
    d = X - mu[f]

    def cov(i: int, j: int) -> NDArray[np.float64]:
        return np.bincount(f, weights=d[:, i] * d[:, j], minlength=n_f) / c

    syy, szz, syz, sxy, sxz = cov(1, 1), cov(2, 2), cov(1, 2), cov(0, 1), cov(0, 2)
    det = syy * szz - syz * syz
    ok = (cnt >= min_count) & (det > 1e-14) & (syy > (0.002) ** 2)
    s_y = np.where(ok, (sxy * szz - sxz * syz) / np.where(ok, det, 1.0), 0.0)
    return np.arctan(np.abs(s_y))


def mean_of(
    values: NDArray[np.float64],
    pt: NDArray[np.int64],
    fr: NDArray[np.int64],
    mask: NDArray[np.bool_],
    n_f: int,
) -> NDArray[np.float64]:
    """Per frame, the mean of ``values[pt]`` over the masked entries (inf where none)."""
    f = fr[mask]
    c = np.bincount(f, minlength=n_f)
    tot = np.bincount(f, weights=values[pt[mask]], minlength=n_f)
    return np.where(c > 0, tot / np.maximum(c, 1), np.inf)


def cone_angle(
    normals: NDArray[np.float64],
    pt: NDArray[np.int64],
    fr: NDArray[np.int64],
    mask: NDArray[np.bool_],
    n_f: int,
    axis_f: NDArray[np.float64],
    a_f: NDArray[np.float64],
    tangent: NDArray[np.bool_],
) -> NDArray[np.float64]:
    """Per frame, angle between the mean normal of the masked entries and ``axis_f`` (inf if none).

    Where ``tangent``, the mean normal's component along ``a_f`` (a unit direction per frame) is
    removed first.
    """
    f, n = fr[mask], normals[pt[mask]]
    m = np.stack([np.bincount(f, weights=n[:, i], minlength=n_f) for i in range(3)], axis=1)
    m = m - np.where(tangent, np.einsum("fi,fi->f", m, a_f), 0.0)[:, None] * a_f
    norm = np.linalg.norm(m, axis=1)
    cos = np.einsum("fi,fi->f", m, axis_f) / np.maximum(norm, 1e-300)
    return np.where(norm > 0, np.arccos(np.clip(cos, -1.0, 1.0)), np.inf)


def normal_agreement(
    normals: NDArray[np.float64],
    pt: NDArray[np.int64],
    fr: NDArray[np.int64],
    mask_a: NDArray[np.bool_],
    mask_b: NDArray[np.bool_],
    n_f: int,
) -> NDArray[np.float64]:
    """Per frame, cosine between the mean normals of two sets of entries (-1 where either is empty)."""

    def mean_normal(mask: NDArray[np.bool_]) -> NDArray[np.float64]:
        f, n = fr[mask], normals[pt[mask]]
        return np.stack([np.bincount(f, weights=n[:, i], minlength=n_f) for i in range(3)], axis=1)

    ma, mb = mean_normal(mask_a), mean_normal(mask_b)
    na, nb = np.linalg.norm(ma, axis=1), np.linalg.norm(mb, axis=1)
    ok = (na > 0) & (nb > 0)
    return np.where(ok, np.einsum("fi,fi->f", ma, mb) / np.maximum(na * nb, 1e-300), -1.0)


def depth_extent(
    z: NDArray[np.float64], mask: NDArray[np.bool_], starts: NDArray[np.int64]
) -> NDArray[np.float64]:
    """Per frame (entries grouped by frame from ``starts``), the range of ``z`` over the masked entries (-inf if none)."""
    hi = np.maximum.reduceat(np.where(mask, z, -np.inf), starts)
    lo = np.minimum.reduceat(np.where(mask, z, np.inf), starts)
    return hi - lo
