"""The jaw sweep: the object points in each frame's finger slab, binned along the baseline.

In a frame ``[b, a x b, a]`` the *finger slab* holds the points with ``|(a x b) . p| <=`` half
the finger width; binned along ``b``, the run of occupied bins around the seed, bounded on both
sides by a gap a finger fits in, is what the jaws squeeze. A coarse pass (:func:`slab_entries`
on a subsample, then :func:`coarse_best_depth` on an occupancy grid) picks the depth worth an
exact evaluation per (seed, orientation); the exact pass (:func:`frame_entries`) takes every
point of the frames it keeps. Metres; ``z`` along ``a``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy.spatial import cKDTree

from byogg.grasp.antipodal.config import AntipodalConfig
from byogg.grasp.antipodal.frames import perp_basis
from byogg.grasp.gripper import group_order

__all__ = [
    "FrameEntries",
    "JawRuns",
    "SweepGeometry",
    "coarse_best_depth",
    "find_runs",
    "frame_entries",
    "jaw_runs",
    "slab_entries",
    "window_any",
]


@dataclass(frozen=True, slots=True)
class SweepGeometry:
    """Derived sizes of the jaw sweep (metres; bins along the baseline of size ``bw``)."""

    half_f: float  # half finger width (slab half-thickness along a x b)
    flen: float  # finger length behind the contact line
    tip: float  # finger tip beyond the contact line
    z_ext: float  # end of the virtual finger extension beyond the contact line
    bw: float  # bin size along b
    gap_bins: int  # empty bins needed beside the run for a finger
    finger_bins: int  # bins spanned by the extra opening / 2 + finger thickness
    x_win: float  # half window along b
    n_bins: int
    b0: int  # bin holding x = 0 (the seed)
    x_lo: float  # left edge of bin 0
    palm_front: float  # depth behind the contact line to which the palm is checked in the sweep
    z_rel_lo: float  # z range (relative to the seed) of the entries
    z_rel_hi: float
    radius: float  # neighbourhood radius around a seed

    @staticmethod
    def build(cfg: AntipodalConfig) -> SweepGeometry:
        g = cfg.gripper
        half_f = g.finger_width_m / 2
        flen = g.base_to_contact_m - g.finger_base_z_m
        tip = g.finger_tip_z_m - g.base_to_contact_m
        z_ext = tip + cfg.finger_extension_m
        bw = cfg.bin_m
        finger_bins = int(math.ceil((cfg.extra_opening_m / 2 + g.finger_thickness_m) / bw))
        gap_bins = finger_bins + 1
        x_win = g.max_width_m + gap_bins * bw
        n_bins = 2 * int(math.ceil(x_win / bw)) + 1
        b0 = n_bins // 2
        deltas = cfg.depth_steps_m
        palm_front = min(flen + cfg.palm_sweep_depth_m, g.base_to_contact_m - g.palm_base_z_m)
        z_rel_lo = -palm_front + deltas[0]
        z_rel_hi = z_ext + deltas[-1]
        radius = math.sqrt(x_win**2 + half_f**2 + max(abs(z_rel_lo), z_rel_hi) ** 2)
        return SweepGeometry(
            half_f=half_f,
            flen=flen,
            tip=tip,
            z_ext=z_ext,
            bw=bw,
            gap_bins=gap_bins,
            finger_bins=finger_bins,
            x_win=x_win,
            n_bins=n_bins,
            b0=b0,
            x_lo=-(b0 + 0.5) * bw,
            palm_front=palm_front,
            z_rel_lo=z_rel_lo,
            z_rel_hi=z_rel_hi,
            radius=radius,
        )


@dataclass(frozen=True, slots=True)
class _Neighbours:
    """The points within ``radius`` of each seed (of its own object with labels), grouped by seed."""

    point: NDArray[np.int64]  # (P,) point indices, grouped by seed
    lens: NDArray[np.int64]  # (S,) neighbours per seed
    first: NDArray[np.int64]  # (S,) offset of each seed's group in ``point``
    far: int  # index of the padding point (appended far away)

    @staticmethod
    def of(
        sp: NDArray[np.float64],
        sweep: NDArray[np.float64],
        radius: float,
        labels: NDArray[np.int64] | None,
        seed_labels: NDArray[np.int64] | None,
    ) -> _Neighbours:
        n_seeds = sp.shape[0]
        pairs = cKDTree(sp).sparse_distance_matrix(cKDTree(sweep), radius, output_type="ndarray")
        if labels is not None and seed_labels is not None:
            pairs = pairs[labels[pairs["j"]] == seed_labels[pairs["i"]]]
        order = group_order(pairs["i"], n_seeds)
        lens = np.bincount(pairs["i"], minlength=n_seeds)
        first = np.concatenate([[0], np.cumsum(lens)[:-1]])
        return _Neighbours(point=pairs["j"][order], lens=lens, first=first, far=sweep.shape[0])

    def padded(self, seeds: NDArray[np.int64]) -> NDArray[np.int64] | None:
        """(k, m) neighbours of ``seeds``, padded with :attr:`far` to the longest (None: none has any)."""
        m = int(self.lens[seeds].max())
        if m == 0:
            return None
        col = np.arange(m)[None, :]
        safe = np.minimum(self.first[seeds][:, None] + col, max(self.point.size - 1, 0))
        return np.where(col < self.lens[seeds][:, None], self.point[safe], self.far)


def _padded_points(sweep: NDArray[np.float64]) -> NDArray[np.float32]:
    """(3, P + 1) float32 coordinates of the points, the padding point (far away) last: one row per axis, so
    that a gather and a shift run along the points (a (P, 3) layout loops over rows of 3)."""
    return np.ascontiguousarray(np.vstack([sweep, np.full((1, 3), 1e6)]).T, dtype=np.float32)


def _rotated(
    pts_t: NDArray[np.float32], idx: NDArray[np.int64], origins: NDArray[np.float32], rot: NDArray[np.float32]
) -> NDArray[np.float32]:
    """(k, r, m) ``rot[i] @ (p - origins[i])`` for the points ``p = idx[i, :]`` of ``pts_t`` (3, P + 1).

    ``idx`` (k, m), ``origins`` (k, 3), ``rot`` (k, r, 3). The same BLAS products, value for value, as on
    the points gathered as (k, m, 3) rows.
    """
    rel = np.take(pts_t, idx, axis=1) - origins.T[:, :, None]  # (3, k, m)
    return np.matmul(rot, rel.transpose(1, 0, 2))


@dataclass(frozen=True, slots=True)
class _SlabTable:
    """Per (seed, approach) row: the basis ``u, v, a`` and each baseline's coefficients in it (float32)."""

    MT: NDArray[np.float32]  # (S, 3 nA, 3): rows u..., v..., a...
    tab: NDArray[np.float32]  # (S nA, 4, nbl): x = qu c + qv s, y = qv cy - qu sy
    ok: NDArray[np.bool_]  # (S nA, nbl) usable orientations
    n_a: int
    nbl: int

    @staticmethod
    def build(
        A_o: NDArray[np.float64],
        B_o: NDArray[np.float64],
        Y_o: NDArray[np.float64],
        o_ok: NDArray[np.bool_],
        nbl: int,
    ) -> _SlabTable:
        n_seeds, n_o = o_ok.shape
        n_a = n_o // nbl
        A = A_o[:, ::nbl, :]  # (S, nA, 3)
        Bm = B_o.reshape(n_seeds, n_a, nbl, 3)
        Ym = Y_o.reshape(n_seeds, n_a, nbl, 3)
        u, v = perp_basis(A)  # per-approach basis across a
        # each baseline b = cos(phi) u + sin(phi) v and a x b = -sin(phi) u + cos(phi) v
        cphi = np.einsum("sanj,saj->san", Bm, u).astype(np.float32)
        sphi = np.einsum("sanj,saj->san", Bm, v).astype(np.float32)
        ysgn = np.sign(np.einsum("sanj,saj->san", Ym, v)).astype(np.float32)  # a x b = ysgn (-sin u + cos v)
        n_rows = n_seeds * n_a
        tab = np.empty((n_rows, 4, nbl), dtype=np.float32)
        tab[:, 0] = cphi.reshape(n_rows, nbl)
        tab[:, 1] = sphi.reshape(n_rows, nbl)
        tab[:, 2] = (cphi * ysgn).reshape(n_rows, nbl)
        tab[:, 3] = (sphi * ysgn).reshape(n_rows, nbl)
        MT = np.concatenate([u, v, A], axis=1).astype(np.float32)
        return _SlabTable(MT=MT, tab=tab, ok=o_ok.reshape(n_rows, nbl), n_a=n_a, nbl=nbl)


def slab_entries(
    sweep: NDArray[np.float64],
    sp: NDArray[np.float64],
    A_o: NDArray[np.float64],
    B_o: NDArray[np.float64],
    Y_o: NDArray[np.float64],
    o_ok: NDArray[np.bool_],
    geo: SweepGeometry,
    chunk: int = 16,
    *,
    n_baselines: int,
    labels: NDArray[np.int64] | None = None,
    seed_labels: NDArray[np.int64] | None = None,
) -> tuple[NDArray, ...]:
    """Points of each (seed, orientation) finger slab, in the frame ``[b, a x b, a]`` at the seed.

    Orientations come in blocks of ``n_baselines`` sharing one approach. Each seed's neighbours
    (within ``geo.radius``; with ``labels``, of its own object only: the others are obstacles,
    checked afterwards) are projected once per approach, then tested against each baseline's
    slab and the depth range. Seeds are processed in chunks of similar neighbourhood sizes,
    padded with a far-away point.

    Returns:
        ``(so, point, x, y, z)`` flat arrays sorted by ``so = seed * O + orientation``; ``x, y, z``
        float32 relative to the seed.
    """
    n_seeds, n_o = o_ok.shape
    table = _SlabTable.build(A_o, B_o, Y_o, o_ok, n_baselines)
    nbr = _Neighbours.of(sp, sweep, geo.radius, labels, seed_labels)
    pts_t = _padded_points(sweep)
    sp32 = sp.astype(np.float32)
    by_size = np.argsort(nbr.lens, kind="stable")  # chunks of similar sizes pad little
    out: list[list[NDArray]] = [[], [], [], [], []]
    for c0 in range(0, by_size.size, chunk):
        ids = by_size[c0 : c0 + chunk]
        idx = nbr.padded(ids)
        if idx is None:
            continue
        for o, part in zip(out, _slab_chunk(ids, idx, pts_t, sp32, table, geo, n_o), strict=True):
            o.append(part)
    if not out[0]:
        z0 = np.zeros(0, dtype=np.float32)
        return np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64), z0, z0.copy(), z0.copy()
    so = np.concatenate(out[0])
    srt = group_order(so, n_seeds * n_o)
    return (so[srt],) + tuple(np.concatenate(o)[srt] for o in out[1:])


def _slab_chunk(
    ids: NDArray[np.int64],
    idx: NDArray[np.int64],
    pts_t: NDArray[np.float32],
    sp32: NDArray[np.float32],
    table: _SlabTable,
    geo: SweepGeometry,
    n_o: int,
) -> tuple[NDArray, ...]:
    """:func:`slab_entries` of the seeds ``ids`` with neighbours ``idx`` (k, m): ``(so, point, x, y, z)``."""
    n_a, nbl = table.n_a, table.nbl
    m = idx.shape[1]
    uvz = _rotated(pts_t, idx, sp32[ids], table.MT[ids])  # (k, 3 nA, m): u..., v..., z... of every point per approach
    qu = uvz[:, :n_a, :, None]  # (k, nA, m, 1)
    qv = uvz[:, n_a : 2 * n_a, :, None]
    z = uvz[:, 2 * n_a :, :, None]
    rows = ids[:, None] * n_a + np.arange(n_a)[None, :]  # (k, nA)
    t = table.tab[rows][:, :, None]  # (k, nA, 1, 4, nbl)
    x = qu * t[..., 0, :] + qv * t[..., 1, :]  # (k, nA, m, nbl)
    y = qv * t[..., 2, :] - qu * t[..., 3, :]
    keep = (np.abs(y) <= np.float32(geo.half_f)) & (np.abs(x) <= np.float32(geo.x_win))
    keep &= table.ok[rows][:, :, None, :]
    keep &= (z >= np.float32(geo.z_rel_lo)) & (z <= np.float32(geo.z_rel_hi))
    fk = np.flatnonzero(keep)  # (c, a, p, j) order
    j = fk % nbl
    fp = fk // nbl  # (c, a, p)
    pp = fp % m
    ca = fp // m  # (c, a)
    return (
        ids[ca // n_a] * n_o + (ca % n_a) * nbl + j,
        idx.reshape(-1)[(ca // n_a) * m + pp],
        x.reshape(-1)[fk],
        y.reshape(-1)[fk],
        uvz[:, 2 * n_a :].reshape(-1)[fp],
    )


def frame_entries(
    sweep: NDArray[np.float64],
    sp: NDArray[np.float64],
    seed_f: NDArray[np.int64],
    A_f: NDArray[np.float64],
    B_f: NDArray[np.float64],
    Y_f: NDArray[np.float64],
    depth_f: NDArray[np.float64],
    geo: SweepGeometry,
    *,
    labels: NDArray[np.int64] | None = None,
    seed_labels: NDArray[np.int64] | None = None,
    chunk: int = 48,
) -> tuple[NDArray, ...]:
    """Points of the finger slab of each frame within the gripper's depth range at the frame's depth.

    Args:
        sweep: (P, 3) points.
        sp: (S, 3) seeds.
        seed_f: (F,) seed of each frame.
        A_f, B_f, Y_f: (F, 3) approach, baseline and ``a x b`` of each frame.
        depth_f: (F,) contact-line depth beyond the seed along ``a``.
        geo: sweep geometry.
        labels, seed_labels: with them, a frame sees only the points of its seed's object.
        chunk: frames processed together.

    Returns:
        ``(frame, point, x, y, z)`` flat arrays sorted by frame; ``z`` relative to the contact
        line, in ``[-palm_front, z_ext]``.
    """
    nbr = _Neighbours.of(sp, sweep, geo.radius, labels, seed_labels)
    pts_t = _padded_points(sweep)
    # rows b, a x b, a; origin at the contact line through the seed
    R = np.stack([B_f, Y_f, A_f], axis=1).astype(np.float32)  # (F, 3, 3)
    org = (sp[seed_f] + depth_f[:, None] * A_f).astype(np.float32)
    half_f, x_win = np.float32(geo.half_f), np.float32(geo.x_win)
    z_lo, z_hi = np.float32(-geo.palm_front), np.float32(geo.z_ext)
    by_size = np.argsort(nbr.lens[seed_f], kind="stable")
    out: list[list[NDArray]] = [[], [], [], [], []]
    for c0 in range(0, by_size.size, chunk):
        fi = by_size[c0 : c0 + chunk]
        idx = nbr.padded(seed_f[fi])
        if idx is None:
            continue
        loc = _rotated(pts_t, idx, org[fi], R[fi])  # (F, 3, m)
        x, y, z = loc[:, 0], loc[:, 1], loc[:, 2]
        keep = (np.abs(y) <= half_f) & (np.abs(x) <= x_win) & (z >= z_lo) & (z <= z_hi)
        c, q = np.nonzero(keep)
        out[0].append(fi[c])
        out[1].append(idx[c, q])
        out[2].append(x[c, q])
        out[3].append(y[c, q])
        out[4].append(z[c, q])
    if not out[0]:
        z0 = np.zeros(0)
        return np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64), z0, z0.copy(), z0.copy()
    fr = np.concatenate(out[0])
    srt = group_order(fr, int(seed_f.size))
    return (
        fr[srt],
        np.concatenate(out[1])[srt],
        np.concatenate(out[2])[srt].astype(np.float64),
        np.concatenate(out[3])[srt].astype(np.float64),
        np.concatenate(out[4])[srt].astype(np.float64),
    )


def window_any(occ: NDArray[np.bool_], k: int) -> NDArray[np.bool_]:
    """Sliding any: ``out[:, j] = occ[:, j : j + k].any(axis=1)``, shape (F, n - k + 1)."""
    n = occ.shape[1]
    out = occ[:, : n - k + 1].copy()
    for i in range(1, k):
        out |= occ[:, i : n - k + 1 + i]
    return out


def find_runs(occ: NDArray[np.bool_], b0: int, gap_bins: int) -> tuple[NDArray, NDArray, NDArray]:
    """Run of bins around ``b0`` bounded on each side by ``gap_bins`` empty bins.

    Args:
        occ: (F, n_bins) occupancy.
        b0: anchor bin.
        gap_bins: empty bins that end the run.

    Returns:
        ``(first_bin (F,), last_bin (F,), bounded (F,))``; bins are meaningful where ``bounded``.
    """
    gap = ~window_any(occ, gap_bins)  # gap[:, j]: bins j .. j + k - 1 empty
    right = gap[:, b0 + 1 :]
    left = gap[:, : b0 - gap_bins + 1]
    r_end = b0 + np.argmax(right, axis=1)  # last run bin = first gap start - 1
    l_end = (left.shape[1] - 1 - np.argmax(left[:, ::-1], axis=1)) + gap_bins
    return l_end, r_end, right.any(axis=1) & left.any(axis=1)


_DZ = 0.005  # depth cell of the coarse pass's occupancy grid, metres


def coarse_best_depth(
    so: NDArray[np.int64],
    ex: NDArray[np.float64],
    ez: NDArray[np.float64],
    n_so: int,
    deltas: NDArray[np.float64],
    geo: SweepGeometry,
    cfg: AntipodalConfig,
    table: tuple[NDArray[np.float64], ...] | None = None,
) -> NDArray[np.int64]:
    """Per (seed, orientation), the depth index worth an exact evaluation (-1: none).

    On an occupancy grid only (bins of ``bin_m`` along ``b``, 5 mm along ``a``): the run must hold
    the seed, be bounded, not wider than the gripper and free of object points where the
    extended fingers go or in front of the palm, and the gripper boxes must keep
    ``table_inlier_m`` off the support plane (``table``: seed heights above it and ``a . n``,
    ``|b . n|``, ``|(a x b) . n|`` per (seed, orientation)). Among such depths, prefer one where
    the points at the run's ends reach the contact line (the fingers touch the object rather
    than the air past it); ties go to the deeper one.
    """
    dz = _DZ
    nb = geo.n_bins
    kd = np.round(deltas / dz).astype(np.int64)  # contact line of each depth, in cells
    nf = int(round(geo.flen / dz))
    ne = max(1, int(round((geo.z_ext - geo.tip) / dz)))
    npf = int(round((geo.palm_front - geo.flen) / dz))  # front of the palm, in cells
    c_lo = int(kd.min()) - nf - npf
    nz = int(kd.max()) + ne - c_lo
    M = _occupancy_bits(so, ex, ez, n_so, geo, c_lo, nz)

    def cells(lo: int, hi: int) -> np.uint32:  # mask of cells lo .. hi - 1
        return np.uint32(sum(1 << (31 - c) for c in range(max(lo, 0), min(hi, nz))))

    rows = np.arange(n_so)
    k = geo.finger_bins
    pad = np.zeros((n_so, k + 2), dtype=bool)
    zcent = geo.tip + (np.arange(32) + c_lo + 0.5) * dz
    best = np.full(n_so, -1, dtype=np.int64)
    best_val = np.full(n_so, -np.inf)
    for j, d in enumerate(deltas):
        top_c = int(kd[j]) - c_lo
        lo_c = top_c - nf
        m_fing = cells(lo_c, top_c)
        fing = (M & m_fing) != 0  # finger depth range
        ext = (M & cells(top_c, top_c + ne)) != 0  # virtual extension past the tips
        l_end, r_end, ok = find_runs(fing, geo.b0, geo.gap_bins)
        ok &= fing[:, geo.b0]  # the seed itself (absent when the orientation is not used)
        if npf:  # object points in front of the palm (it spans nearly the whole window along b)
            ok &= ~((M & cells(lo_c - npf, lo_c)) != 0).any(axis=1)
        ok &= (r_end - l_end - 1) * geo.bw <= cfg.gripper.max_width_m  # extremes lie inside the end bins
        # object points past the tips where a finger would be: bins r+2 .. r+k+1 and l-k-1 .. l-2
        W = window_any(np.concatenate([pad, ext, pad], axis=1), k)
        ok &= ~W[rows, r_end + 2 + (k + 2)] & ~W[rows, l_end - 1 - k + (k + 2)]
        # deepest occupied cell (the lowest set bit) of the finger range at the run's end bins
        rr, ll = np.clip(r_end, 1, nb - 1), np.clip(l_end, 0, nb - 2)
        ends = (M[rows, rr] | M[rows, rr - 1] | M[rows, ll] | M[rows, ll + 1]) & m_fing
        low = (ends & (~ends + np.uint32(1))).astype(np.float64)
        deep = 31 - (np.frexp(low)[1] - 1)
        reach = np.where(ends != 0, zcent[np.clip(deep, 0, 31)] - d, -np.inf)
        if table is not None:
            ok &= _lowest_box_point(table, d, l_end, r_end, geo, cfg) >= cfg.table_inlier_m
        val = -np.maximum(0.0, -reach - 0.5 * cfg.max_contact_offset_m)
        better = ok & (val >= best_val)
        best[better] = j
        best_val[better] = val[better]
    return best


def _occupancy_bits(
    so: NDArray[np.int64],
    ex: NDArray[np.float64],
    ez: NDArray[np.float64],
    n_so: int,
    geo: SweepGeometry,
    c_lo: int,
    nz: int,
) -> NDArray[np.uint32]:
    """(n_so, n_bins) occupancy, one bit per depth cell (bit ``31 - c`` for cell ``c``) of a uint32 per bin."""
    nb = geo.n_bins
    zc = np.floor((ez - geo.tip) / _DZ).astype(np.int64) - c_lo  # cell c: z in tip + (c + c_lo + [0, 1)) dz
    inside = (zc >= 0) & (zc < nz)
    xb = np.clip(np.floor((ex - geo.x_lo) / geo.bw).astype(np.int64), 0, nb - 1)
    if nz > 32:  # pragma: no cover - the gripper and depth steps keep nz well below 32
        raise ValueError(f"coarse pass: {nz} depth cells do not fit 32 bits")
    M = np.zeros(n_so * nb, dtype=np.uint32)
    np.bitwise_or.at(M, (so * nb + xb)[inside], np.left_shift(np.uint32(1), (31 - zc[inside]).astype(np.uint32)))
    return M.reshape(n_so, nb)


def _lowest_box_point(
    table: tuple[NDArray[np.float64], ...],
    d: float,
    l_end: NDArray[np.int64],
    r_end: NDArray[np.int64],
    geo: SweepGeometry,
    cfg: AntipodalConfig,
) -> NDArray[np.float64]:
    """Height above the support plane of the lowest corner of the finger and palm boxes (and the hand envelope).

    ``table``: ``(h, a . n, |b . n|, |(a x b) . n|)`` per (seed, orientation), with the contact
    line at depth ``d`` and the jaws around bins ``l_end .. r_end``.
    """
    g = cfg.gripper
    h, an, bn, yn = table
    x_far = np.maximum(np.abs(geo.x_lo + (r_end + 1) * geo.bw), np.abs(geo.x_lo + l_end * geo.bw))
    x_far = x_far + cfg.extra_opening_m / 2 + g.finger_thickness_m
    fingers = h + d * an + np.minimum(geo.tip * an, -geo.flen * an) - x_far * bn - geo.half_f * yn
    z_base = -g.base_to_contact_m + g.palm_base_z_m
    palm = (
        h
        + d * an
        + np.minimum(z_base * an, -geo.flen * an)
        - g.palm_width_m / 2 * bn
        - g.palm_depth_m / 2 * yn
    )
    low = np.minimum(fingers, palm)
    if cfg.hand_envelope_m:  # the hand's envelope, centred between the run's ends
        hx, hy, z0, z1 = cfg.hand_envelope_m
        xc = np.abs(geo.x_lo + 0.5 * (r_end + 1 + l_end) * geo.bw)
        low = np.minimum(low, h + d * an + np.minimum(z0 * an, z1 * an) - (hx + xc) * bn - hy * yn)
    return low


@dataclass(frozen=True, slots=True)
class FrameEntries:
    """The exact pass's entries: the points of each frame's finger slab, flat and grouped by frame.

    Coordinates in the frame ``[b, a x b, a]`` at the frame's contact line through its seed, metres.
    """

    frame: NDArray[np.int64]  # (E,) frame of each entry, sorted
    point: NDArray[np.int64]  # (E,) its sweep point
    x: NDArray[np.float64]  # (E,) along b
    y: NDArray[np.float64]  # (E,) along a x b
    z: NDArray[np.float64]  # (E,) along a, relative to the contact line
    starts: NDArray[np.int64]  # (F,) first entry of each frame (every frame has one)
    n: int  # F


@dataclass(frozen=True, slots=True)
class JawRuns:
    """The run each frame's jaws squeeze, (F,) arrays unless noted; metres along ``b``.

    Attributes:
        in_run: (E,) entries in the run (finger depth range, run bins).
        xmin, xmax: extremes of the run's points (the contacts).
        zmin: deepest point of the run behind the contact line (``-zmin``: how deep the object reaches).
        n_run: points in the run (between the jaws).
        width: opening, the run's width plus ``extra_opening_m``, at most the gripper's.
        xc: centre of the run.
        ok: the run is bounded, fits the gripper, holds enough points, and no object point lies
            where the fingers (extended past the tips) or the front of the palm go.
    """

    in_run: NDArray[np.bool_]
    xmin: NDArray[np.float64]
    xmax: NDArray[np.float64]
    zmin: NDArray[np.float64]
    n_run: NDArray[np.int64]
    width: NDArray[np.float64]
    xc: NDArray[np.float64]
    ok: NDArray[np.bool_]


def jaw_runs(ent: FrameEntries, geo: SweepGeometry, cfg: AntipodalConfig) -> JawRuns:
    """The run of occupied bins around each frame's seed that its jaws squeeze (see :class:`JawRuns`)."""
    g = cfg.gripper
    n_f, fr, ex_f, zz, starts = ent.n, ent.frame, ent.x, ent.z, ent.starts
    in_fing = (zz >= -geo.flen) & (zz <= geo.tip)
    xb = np.clip(np.floor((ex_f - geo.x_lo) / geo.bw).astype(np.int64), 0, geo.n_bins - 1)
    occ = np.zeros(n_f * geo.n_bins, dtype=bool)
    occ[fr[in_fing] * geo.n_bins + xb[in_fing]] = True
    l_end, r_end, run_ok = find_runs(occ.reshape(n_f, geo.n_bins), geo.b0, geo.gap_bins)
    in_run = in_fing & (xb >= l_end[fr]) & (xb <= r_end[fr])
    xmin = np.minimum.reduceat(np.where(in_run, ex_f, np.inf), starts)
    xmax = np.maximum.reduceat(np.where(in_run, ex_f, -np.inf), starts)
    zmin = np.minimum.reduceat(np.where(in_run, zz, np.inf), starts)
    n_run = np.bincount(fr[in_run], minlength=n_f)
    span = xmax - xmin
    width = np.minimum(span + cfg.extra_opening_m, g.max_width_m)
    ok = (
        run_ok
        & (span <= g.max_width_m - 2 * cfg.min_clearance_m)
        & (n_run >= max(1, cfg.min_points_between_jaws))
    )
    xc = 0.5 * (xmin + xmax)
    # fingers (extended past the tips) and the front of the palm must not hold object points
    dx = np.abs(ex_f - xc[fr])
    hw = 0.5 * width[fr]
    hit = (dx >= hw) & (dx <= hw + g.finger_thickness_m) & (zz >= -geo.flen)
    hit |= (zz < -geo.flen) & (dx <= g.palm_width_m / 2)
    ok &= np.bincount(fr[hit], minlength=n_f) <= cfg.collision_tolerance_points
    return JawRuns(in_run=in_run, xmin=xmin, xmax=xmax, zmin=zmin, n_run=n_run, width=width, xc=xc, ok=ok)
