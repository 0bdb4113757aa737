"""The hidden back of objects standing on a plane, completed by their symmetry about a vertical axis.

Most graspable things (bottles, cans, balls, boxes, mugs without their handle) are symmetric
under a half turn about a vertical axis through their centre. In each horizontal slice of each
cluster the camera sees the front of the cross-section between two *silhouette points*, where
the (horizontal projections of the) viewing rays are tangent to it; for a centrally symmetric
section they are symmetric about its centre. The centre is their midpoint pushed away from the
camera by ``rho^2 / D`` (exact for a circle of half-chord ``rho`` seen from distance ``D``), or
the centre of a circle fitted to a round slice; every visible point of the slice, turned half a
turn about the vertical through the centre, is a point of the hidden back, and its normal turns
with it (outward, away from the camera). A box seen face-on has an unknown depth: its mirror
then coincides with its front.

A slice is completed only where its outline is a silhouette of a solid section: enough points,
not too wide, not seen from above, not cut by the image border, not an occlusion boundary (a
nearer object hiding what lies beyond), with no points beyond the chord (a hollow opening, a
top face) and no gap along the arc (a handle).

Camera frame (OpenCV: x right, y down, z forward), the camera centre at the origin, metres;
in-plane coordinates as :func:`byogg.grasp.surface.planes.plane_axes`, so the camera's foot
point is ``(0, 0)``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from byogg.grasp.surface.planes import SupportPlane, plane_axes
from byogg.grasp.surface.visibility import DepthBuffer

__all__ = ["symmetric_completion"]


def symmetric_completion(
    points_m: NDArray[np.floating],
    normals: NDArray[np.floating],
    labels: NDArray[np.int64],
    plane: SupportPlane,
    *,
    slice_m: float = 0.01,
    min_slice_points: int = 4,
    max_half_width_m: float = 0.08,
    max_azimuth_range_rad: float = 1.2,
    truncated: NDArray[np.bool_] | None = None,
    max_chord_excess_m: float = 0.005,
    max_beyond_fraction: float = 0.1,
    max_arc_gap_m: float = 0.015,
    support_m: NDArray[np.floating] | None = None,
    support_labels: NDArray[np.int64] | None = None,
    support_truncated: NDArray[np.bool_] | None = None,
    depth_buffer: DepthBuffer | None = None,
    probe_m: float = 0.006,
    occlusion_margin_m: float = 0.01,
    axis_mode: str = "object",
    axis_tolerance_m: float = 0.02,
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.int64]]:
    """The hidden back of objects standing on ``plane``, by their symmetry about a vertical axis (see the module).

    Args:
        points_m: (N, 3) object points, camera frame, metres.
        normals: (N, 3) their outward unit normals.
        labels: (N,) cluster of each point (negative: not completed).
        plane: the support plane (its normal is "up").
        slice_m: slice thickness along the normal.
        min_slice_points: slices with fewer points are not completed.
        max_half_width_m: slices whose silhouette points are farther apart than twice this are
            not completed (walls, big furniture: nothing to grasp across).
        max_azimuth_range_rad: slices spanning a wider angle about the camera's foot point are
            not completed (the camera looks down on them from above).
        truncated: (N,) points at the edge of the field of view; a slice whose silhouette point
            is one of them is cut by the image border and not completed.
        max_chord_excess_m: points farther than this beyond the chord between the silhouette
            points (away from the camera) ...
        max_beyond_fraction: ... may be at most this fraction of a completed slice.
        max_arc_gap_m: a completed slice's points, in order of azimuth, are no farther apart than this.
        support_m, support_labels, support_truncated: denser points of the same objects (the
            whole cloud, where ``points_m`` is a voxel subsample) that the slices' outlines are
            taken from instead (default: ``points_m`` itself): sampled points fall short of a
            smooth silhouette toward the camera, the more so the sparser they are.
        depth_buffer: with it, a slice is completed only if the camera sees farther away (or
            knows nothing) ``probe_m`` beyond both silhouette points, by ``occlusion_margin_m``.
        probe_m, occlusion_margin_m: see ``depth_buffer``.
        axis_mode: ``"object"``: one vertical axis per cluster (the weighted median of its
            slices' centres; slices farther than ``axis_tolerance_m`` from it are left out);
            ``"slice"``: each slice turns about its own centre.
        axis_tolerance_m: see ``axis_mode``.

    Returns:
        ``(points (M, 3), normals (M, 3), source (M,))``: the mirrored points, their normals and
        the index of the point each comes from.
    """
    # (over 80 lines by its 17 tuning parameters and their docs; the steps are the helpers below)
    pts = np.asarray(points_m, dtype=np.float64)
    nrm = np.asarray(normals, dtype=np.float64)
    empty = (np.zeros((0, 3)), np.zeros((0, 3)), np.zeros(0, dtype=np.int64))
    if support_m is None:
        support_m, support_labels, support_truncated = pts, labels, truncated
    sup = np.asarray(support_m, dtype=np.float64)
    sup_lab = np.asarray(support_labels, dtype=np.int64)
    sel = np.flatnonzero(sup_lab >= 0)
    tgt = np.flatnonzero(np.asarray(labels) >= 0)
    if sel.size == 0 or tgt.size == 0:
        return empty
    up = plane.normal
    axes = plane_axes(up)
    lab = sup_lab[sel]
    n_lab = int(max(lab.max(), np.asarray(labels)[tgt].max())) + 1
    h_tgt = plane.signed_distance(pts[tgt])
    s = _slices(sup[sel] @ axes.T, plane.signed_distance(sup[sel]), lab, h_tgt, n_lab, slice_m)
    ok = (
        (s.counts >= min_slice_points)
        & (s.rho <= max_half_width_m)
        & (s.span <= max_azimuth_range_rad)
        & (s.dist > 1.2 * s.rho)
    )
    if support_truncated is not None:
        cut = np.asarray(support_truncated, dtype=bool)[sel][s.order]
        ok &= ~cut[s.starts] & ~cut[s.ends - 1]
    if depth_buffer is not None:  # occlusion boundaries are not silhouettes
        ok &= ~_occluded(s, ok, plane, axes, depth_buffer, slice_m, probe_m, occlusion_margin_m)
    shape_ok = _solid_sections(s, max_chord_excess_m, max_beyond_fraction, max_arc_gap_m)
    centre, circ_ok = _slice_centres(s, max_half_width_m)
    ok = ok & (circ_ok | shape_ok)
    if axis_mode != "slice":
        g_lab = s.key // s.n_slices
        axis_c = _object_axes(centre, np.where(ok, s.rho**4, 0.0), g_lab, n_lab)
        ok &= np.linalg.norm(centre - axis_c[g_lab], axis=1) <= axis_tolerance_m
        centre = axis_c[g_lab]
    # mirror the target points through their slice's centre
    t_lab = np.asarray(labels, dtype=np.int64)[tgt]
    t_key = t_lab * s.n_slices + np.floor((h_tgt - s.h0) / slice_m).astype(np.int64)
    pos = np.searchsorted(s.key, t_key)
    pos = np.clip(pos, 0, s.key.size - 1)
    found = (s.key[pos] == t_key) & ok[pos]
    src = tgt[found]
    c = centre[pos[found]]
    shift = 2.0 * (c - pts[src] @ axes.T) @ axes  # (M, 3) in-plane displacement
    out_p = pts[src] + shift
    n_src = nrm[src]
    out_n = -n_src + 2.0 * (n_src @ up)[:, None] * up
    return out_p, out_n, src.astype(np.int64)


@dataclass(frozen=True, slots=True)
class _Slices:
    """The slices of the clusters: their points sorted by slice, then by azimuth about the foot point.

    ``E`` sorted entries, ``G`` slices; in-plane coordinates in metres.
    """

    order: NDArray[np.int64]  # (E,) sort order of the support points
    key: NDArray[np.int64]  # (G,) label * n_slices + slice index of each slice
    n_slices: int
    h0: float  # height of the bottom of slice 0 above the plane
    starts: NDArray[np.int64]  # (G,) first entry of each slice
    ends: NDArray[np.int64]  # (G,) one past its last entry
    counts: NDArray[np.int64]  # (G,)
    group: NDArray[np.int64]  # (E,) slice of each entry
    uv: NDArray[np.float64]  # (E, 2) in-plane coordinates of the entries
    lo: NDArray[np.float64]  # (G, 2) first silhouette point (smallest azimuth)
    hi: NDArray[np.float64]  # (G, 2) last silhouette point
    span: NDArray[np.float64]  # (G,) azimuth range
    mid: NDArray[np.float64]  # (G, 2) midpoint of the silhouette points
    rho: NDArray[np.float64]  # (G,) half their distance
    dist: NDArray[np.float64]  # (G,) distance of the midpoint from the foot point


def _slices(
    uv: NDArray[np.float64],
    h: NDArray[np.float64],
    lab: NDArray[np.int64],
    h_targets: NDArray[np.float64],
    n_lab: int,
    slice_m: float,
) -> _Slices:
    """Slices of the support points ``uv`` (in-plane), ``h`` (heights), ``lab`` (labels >= 0)."""
    # azimuth about the foot point, relative to each cluster's mean direction (no wrap-around)
    dirs = uv / np.maximum(np.linalg.norm(uv, axis=1, keepdims=True), 1e-9)
    mean = np.stack([np.bincount(lab, weights=dirs[:, i], minlength=n_lab) for i in range(2)], axis=1)
    mean /= np.maximum(np.linalg.norm(mean, axis=1, keepdims=True), 1e-12)
    md = mean[lab]
    phi = np.arctan2(md[:, 0] * dirs[:, 1] - md[:, 1] * dirs[:, 0], np.einsum("ij,ij->i", md, dirs))
    h0 = min(h.min(), h_targets.min())
    sl = np.floor((h - h0) / slice_m).astype(np.int64)
    n_sl = int(np.floor((max(h.max(), h_targets.max()) - h0) / slice_m)) + 1
    key = lab * n_sl + sl
    order = np.lexsort((phi, key))
    ks = key[order]
    starts = np.flatnonzero(np.r_[True, ks[1:] != ks[:-1]])
    ends = np.r_[starts[1:], ks.size]
    counts = ends - starts
    us = uv[order]
    ps = phi[order]
    p_lo, p_hi = us[starts], us[ends - 1]
    mid = 0.5 * (p_lo + p_hi)
    return _Slices(
        order=order,
        key=ks[starts],
        n_slices=n_sl,
        h0=h0,
        starts=starts,
        ends=ends,
        counts=counts,
        group=np.repeat(np.arange(starts.size), counts),
        uv=us,
        lo=p_lo,
        hi=p_hi,
        span=ps[ends - 1] - ps[starts],
        mid=mid,
        rho=0.5 * np.linalg.norm(p_hi - p_lo, axis=1),
        dist=np.linalg.norm(mid, axis=1),
    )


def _occluded(
    s: _Slices,
    ok: NDArray[np.bool_],
    plane: SupportPlane,
    axes: NDArray[np.float64],
    depth_buffer: DepthBuffer,
    slice_m: float,
    probe_m: float,
    occlusion_margin_m: float,
) -> NDArray[np.bool_]:
    """(G,) slices (among ``ok``) with a silhouette point where the camera saw a nearer surface just beyond it."""
    out = np.zeros(s.key.size, dtype=bool)
    g_idx = np.flatnonzero(ok)
    hs = s.h0 + (s.key[g_idx] % s.n_slices + 0.5) * slice_m
    for p_ext, other in ((s.lo, s.hi), (s.hi, s.lo)):
        e = p_ext[g_idx]
        radial = e / np.maximum(np.linalg.norm(e, axis=1, keepdims=True), 1e-9)
        lateral = np.stack([-radial[:, 1], radial[:, 0]], axis=1)
        lateral *= np.where(np.einsum("ij,ij->i", lateral, e - other[g_idx]) < 0, -1.0, 1.0)[:, None]
        probe2 = e + probe_m * lateral
        probe = probe2 @ axes + (hs - plane.offset_m)[:, None] * plane.normal  # back to 3D (n . p + d = h)
        z_obs = depth_buffer.nearest_depth(probe)
        out[g_idx[z_obs < probe[:, 2] - occlusion_margin_m]] = True
    return out


def _solid_sections(
    s: _Slices, max_chord_excess_m: float, max_beyond_fraction: float, max_arc_gap_m: float
) -> NDArray[np.bool_]:
    """(G,) slices whose points form one arc on the camera's side of the chord between the silhouette points.

    A solid convex section shows no points beyond the chord (a hollow opening or a top face seen
    from above does) and no gap along the arc (a handle standing off the body leaves one).
    """
    chord = s.hi - s.lo
    nrm_c = np.stack([-chord[:, 1], chord[:, 0]], axis=1) / np.maximum(s.rho * 2, 1e-9)[:, None]
    nrm_c *= np.where(np.einsum("ij,ij->i", nrm_c, -s.lo) < 0, -1.0, 1.0)[:, None]  # toward the camera
    beyond = np.einsum("ij,ij->i", s.uv - s.lo[s.group], nrm_c[s.group]) < -max_chord_excess_m
    shape_ok = np.bincount(s.group, weights=beyond, minlength=s.key.size) <= max_beyond_fraction * s.counts
    step = np.linalg.norm(np.diff(s.uv, axis=0), axis=1)
    same = s.group[1:] == s.group[:-1]
    gap = np.zeros(s.key.size)
    np.maximum.at(gap, s.group[1:][same], step[same])
    return shape_ok & (gap <= max_arc_gap_m)


def _slice_centres(s: _Slices, max_radius_m: float) -> tuple[NDArray[np.float64], NDArray[np.bool_]]:
    """``(centre (G, 2), round (G,))``: each slice's centre, from a fitted circle where the slice is round."""
    # the tangent points of a circle seen from the foot point lie rho^2 / D in front of its centre;
    # applied to every outline (for a sharp corner it overshoots, but sampled silhouettes fall
    # short toward the camera by about as much: on rendered scenes this is the better estimate)
    d = np.maximum(s.dist, 1e-9)
    centre = s.mid + (s.rho**2 / d)[:, None] * s.mid / d[:, None]
    # a round section (a can, a ball, a bottle's body) is a circle: its centre is known from the
    # visible arc alone, whatever the sampling at the silhouettes
    circ_c, circ_ok = _fit_circles(s.uv, s.group, s.key.size, max_radius_m)
    return np.where(circ_ok[:, None], circ_c, centre), circ_ok


def _object_axes(
    centre: NDArray[np.float64], weight: NDArray[np.float64], g_lab: NDArray[np.int64], n_lab: int
) -> NDArray[np.float64]:
    """(L, 2) per label, the weighted median (per coordinate) of its slices' centres.

    The weights are ``rho^4`` of the slices kept (the widest slices, a sphere's equator, know the
    axis best), 0 elsewhere.
    """
    axis_c = np.zeros((n_lab, 2))
    for i in range(2):
        o = np.lexsort((centre[:, i], g_lab))
        cw = np.cumsum(weight[o])
        lab_o = g_lab[o]
        tot = np.bincount(lab_o, weights=weight[o], minlength=n_lab)
        first = np.searchsorted(lab_o, np.arange(n_lab))
        before = np.concatenate([[0.0], cw])[first]
        half = before + 0.5 * tot
        # the first entry of each label whose cumulative weight reaches half of its total
        reach = np.flatnonzero(cw >= half[lab_o])
        first_reach = np.full(n_lab, o.size)
        np.minimum.at(first_reach, lab_o[reach], reach)
        has = first_reach < o.size
        axis_c[has, i] = centre[o[first_reach[has]], i]
    return axis_c


def _fit_circles(
    q: NDArray[np.float64], grp: NDArray[np.int64], n_g: int, max_radius_m: float
) -> tuple[NDArray[np.float64], NDArray[np.bool_]]:
    """Least-squares (Kasa) circle per group of 2-D points; ``(centres (G, 2), ok (G,))``.

    ``ok`` where the group's points lie on the circle (RMS residual <= 1.5 mm) over at least a
    radian of it, with a radius between 5 mm and ``max_radius_m``.
    """
    cnt = np.bincount(grp, minlength=n_g).astype(np.float64)
    c = np.maximum(cnt, 1.0)
    off = np.stack([np.bincount(grp, weights=q[:, i], minlength=n_g) for i in range(2)], axis=1) / c[:, None]
    x, y = (q - off[grp]).T
    b = -(x * x + y * y)

    def s(w: NDArray[np.float64]) -> NDArray[np.float64]:
        return np.bincount(grp, weights=w, minlength=n_g)

    sxx, sxy, syy, sx, sy = s(x * x), s(x * y), s(y * y), s(x), s(y)
    M = np.stack(
        [np.stack([sxx, sxy, sx], -1), np.stack([sxy, syy, sy], -1), np.stack([sx, sy, cnt], -1)], axis=1
    )
    rhs = np.stack([s(x * b), s(y * b), s(b)], axis=1)
    ok = (cnt >= 6) & (np.abs(np.linalg.det(M)) > 1e-30)
    sol = np.zeros((n_g, 3))
    if ok.any():
        sol[ok] = np.linalg.solve(M[ok], rhs[ok][..., None])[..., 0]
    o = -0.5 * sol[:, :2]
    r2 = (o * o).sum(axis=1) - sol[:, 2]
    r = np.sqrt(np.maximum(r2, 0.0))
    dx, dy = x - o[grp, 0], y - o[grp, 1]
    res = np.sqrt(np.maximum(s((np.hypot(dx, dy) - r[grp]) ** 2) / c, 0.0))
    ang = np.arctan2(dy, dx)
    # angular extent of the points about the centre (their directions' spread; no wrap-around issue
    # for arcs under a half turn, which is all a camera sees of a round section)
    mean = np.stack([s(np.cos(ang)), s(np.sin(ang))], axis=1) / c[:, None]
    extent = 2.0 * np.arccos(np.clip(np.linalg.norm(mean, axis=1), 0.0, 1.0))  # ~ for points spread evenly
    ok &= (r2 > 0) & (r >= 0.005) & (r <= max_radius_m) & (res <= 0.0015) & (extent >= 1.0)
    return o + off, ok
