"""PointNet++ operators of Contact-GraspNet in pure PyTorch, with the semantics of the original kernels.

Written here rather than taken from a PointNet++ port because the ports differ from the kernels that
NVIDIA's weights were trained with (random FPS start, sorted or unordered ball queries, other
interpolation epsilons); these follow the original TF ops (``pointnet2/tf_ops``) step for step, in
float32, and run the same on CPU and CUDA. Distances are computed chunk by chunk (``chunk_elems``
distances at a time), so memory stays bounded for 20 000 points on a laptop.

Semantics (``b`` batch, ``n`` points, ``m`` centres or queries; indices are int64):

* :func:`farthest_point_sample`: starts at index 0; each step takes the point whose squared distance
  ``(dx^2 + dy^2) + dz^2`` to the chosen set is largest. Ties go to the point the CUDA kernel's
  512-thread reduction keeps: the smallest ``index % 512``, then the smallest index (for ``n <= 512``
  that is the smallest index).
* :func:`ball_query`: for each centre, the FIRST ``nsample`` point indices in ascending index order
  with ``max(sqrt(d^2), 1e-20) < radius``; when fewer are found the rest repeat the first hit
  (a centre with no hit gets index 0; it cannot happen when the centres are drawn from the points).
* :func:`group_points`: a gather, ``points[idx]``.
* :func:`three_nn`: the three nearest known points by squared distance, ascending, ties to the lower
  index; with fewer than three known points the missing ones are index 0 at distance ``inf``
  (the kernel's 1e40 in float32).
* :func:`three_interpolate`: ``p[i1] w1 + p[i2] w2 + p[i3] w3``; :func:`inverse_distance_weights` are
  ``(1 / max(d^2, 1e-10))`` normalised to sum 1, i.e. inverse *squared* distance.
"""

from __future__ import annotations

import torch

__all__ = [
    "FPS_BLOCK_SIZE",
    "farthest_point_sample",
    "gather_points",
    "ball_query",
    "group_points",
    "three_nn",
    "inverse_distance_weights",
    "three_interpolate",
]

FPS_BLOCK_SIZE = 512
"""Threads per block of the original FPS kernel; its tie rule depends on it."""

_CHUNK_ELEMS = 1 << 22


def _sq_dist(a: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
    """(..., p, 3) and (..., q, 3) -> (..., p, q) float32 squared distances summed as ``(dx^2 + dy^2) + dz^2``."""
    d = a[..., :, None, :] - b[..., None, :, :]
    d = d * d
    return (d[..., 0] + d[..., 1]) + d[..., 2]


def _check_xyz(xyz: torch.Tensor, name: str) -> None:
    if xyz.ndim != 3 or xyz.shape[-1] != 3:
        raise ValueError(f"{name}: expected (B, N, 3), got {tuple(xyz.shape)}")


def farthest_point_sample(xyz: torch.Tensor, npoint: int) -> torch.Tensor:
    """Deterministic farthest-point sampling from index 0.

    Args:
        xyz: (B, N, 3) float32 points.
        npoint: number of samples (may exceed N: the last point repeats as the kernel's does).

    Returns:
        (B, npoint) int64 indices into N.
    """
    _check_xyz(xyz, "farthest_point_sample")
    b, n, _ = xyz.shape
    out = torch.zeros(b, npoint, dtype=torch.long, device=xyz.device)
    if npoint <= 1 or n == 0:
        return out
    k = torch.arange(n, device=xyz.device)
    # keep the running distances in the order (k % 512, k): torch.argmax's first maximum is then the
    # point the kernel's reduction keeps on ties
    perm = torch.argsort((k % FPS_BLOCK_SIZE) * n + k)
    for i in range(b):
        px, py, pz = (xyz[i, perm, c].contiguous() for c in range(3))
        temp = torch.full((n,), 1e38, dtype=xyz.dtype, device=xyz.device)
        d, t = torch.empty_like(temp), torch.empty_like(temp)
        old = torch.zeros((), dtype=torch.long, device=xyz.device)
        for j in range(1, npoint):
            q = xyz[i, old]
            torch.sub(px, q[0], out=d).mul_(d)
            d.add_(torch.sub(py, q[1], out=t).mul_(t))  # separate multiply and add: (dx^2 + dy^2) + dz^2, no FMA
            d.add_(torch.sub(pz, q[2], out=t).mul_(t))
            torch.minimum(temp, d, out=temp)
            old = perm[torch.argmax(temp)]
            out[i, j] = old
    return out


def gather_points(points: torch.Tensor, idx: torch.Tensor) -> torch.Tensor:
    """(B, N, C) and (B, M) int64 -> (B, M, C)."""
    return torch.gather(points, 1, idx[..., None].expand(-1, -1, points.shape[-1]))


def ball_query(
    xyz: torch.Tensor,
    centres: torch.Tensor,
    radii: list[float] | tuple[float, ...],
    nsamples: list[int] | tuple[int, ...],
    *,
    chunk_elems: int = _CHUNK_ELEMS,
) -> list[torch.Tensor]:
    """First-in-index-order ball query at several radii (one distance computation for all of them).

    Args:
        xyz: (B, N, 3) float32 points.
        centres: (B, M, 3) float32 query centres.
        radii: one radius per scale, metres (compared in float32).
        nsamples: neighbours per scale.
        chunk_elems: distances held at once (memory bound; the result does not depend on it).

    Returns:
        one (B, M, nsample) int64 index tensor per scale.
    """
    _check_xyz(xyz, "ball_query xyz")
    _check_xyz(centres, "ball_query centres")
    b, n, _ = xyz.shape
    m = centres.shape[1]
    outs = [torch.zeros(b, m, ns, dtype=torch.long, device=xyz.device) for ns in nsamples]
    if m == 0 or n == 0:
        return outs
    r32 = [torch.tensor(r, dtype=torch.float32, device=xyz.device) for r in radii]
    # candidates by squared distance, with a margin above the largest radius (sqrt is monotonic and
    # correctly rounded), then the kernel's own test max(sqrt(d^2), 1e-20) < r on them; centres go in
    # spatially compact groups, each against the points of its bounding box grown by the radius (an
    # ascending subset, so the hits keep their index order)
    rmax = float(max(radii))
    pre = rmax**2 * (1 + 1e-5) + 1e-30
    group = max(1, min(64, chunk_elems // max(n, 1)))
    for i in range(b):
        pts, cen = xyz[i], centres[i]
        for ids in _spatial_groups(cen, group):
            c = cen[ids]
            lo, hi = c.amin(0) - (rmax * 1.0001 + 1e-7), c.amax(0) + (rmax * 1.0001 + 1e-7)
            sub = torch.nonzero(((pts >= lo) & (pts <= hi)).all(dim=1)).squeeze(1)
            p = pts[sub]
            d2 = torch.sub(c[:, 0:1], p[None, :, 0]).square_()
            d2.add_(torch.sub(c[:, 1:2], p[None, :, 1]).square_())
            d2.add_(torch.sub(c[:, 2:3], p[None, :, 2]).square_())
            rows, cols = torch.nonzero(d2 < pre, as_tuple=True)  # row-major: each row's hits in index order
            dist = torch.sqrt(d2[rows, cols]).clamp_min_(1e-20)
            cols = sub[cols]
            for out, r, ns in zip(outs, r32, nsamples, strict=True):
                sel = dist < r
                out[i, ids] = _first_hits(rows[sel], cols[sel], ids.numel(), ns)
    return outs


def _spatial_groups(centres: torch.Tensor, size: int) -> list[torch.Tensor]:
    """(M, 3) -> index tensors of about ``size`` centres each, close together (sorted by a coarse grid cell)."""
    m = centres.shape[0]
    cells = max(1, round((m / size) ** (1 / 3)))
    lo, hi = centres.amin(0), centres.amax(0)
    g = ((centres - lo) / torch.clamp_min(hi - lo, 1e-9) * cells).long().clamp_(0, cells - 1)
    order = torch.argsort((g[:, 0] * cells + g[:, 1]) * cells + g[:, 2], stable=True)
    return list(torch.split(order, size))


def _first_hits(rows: torch.Tensor, cols: torch.Tensor, n_rows: int, nsample: int) -> torch.Tensor:
    """Hits (row, column) in row-major order -> (n_rows, nsample): each row's first ``nsample`` columns,
    padded with its first (0 for a row without hits)."""
    counts = torch.bincount(rows, minlength=n_rows)
    rank = torch.arange(rows.numel(), device=rows.device) - (torch.cumsum(counts, 0) - counts)[rows]
    keep = rank < nsample
    buf = torch.zeros(n_rows, nsample, dtype=torch.long, device=rows.device)
    buf[rows[keep], rank[keep]] = cols[keep]
    slot = torch.arange(nsample, device=rows.device)
    return torch.where(slot[None, :] < counts.clamp(max=nsample)[:, None], buf, buf[:, :1])


def group_points(points: torch.Tensor, idx: torch.Tensor) -> torch.Tensor:
    """(B, N, C) and (B, M, S) int64 -> (B, M, S, C)."""
    b, m, s = idx.shape
    flat = gather_points(points, idx.reshape(b, m * s))
    return flat.reshape(b, m, s, points.shape[-1])


def three_nn(queries: torch.Tensor, known: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """Three nearest known points of each query.

    Args:
        queries: (B, N, 3) float32.
        known: (B, M, 3) float32.

    Returns:
        ``(dist2 (B, N, 3) float32 squared distances ascending, idx (B, N, 3) int64)``.
    """
    _check_xyz(queries, "three_nn queries")
    _check_xyz(known, "three_nn known")
    b, n, _ = queries.shape
    m = known.shape[1]
    d2 = _sq_dist(queries, known)
    d2s, idx = torch.sort(d2, dim=2, stable=True)
    k = min(3, m)
    dist = torch.full((b, n, 3), float("inf"), dtype=queries.dtype, device=queries.device)
    out = torch.zeros(b, n, 3, dtype=torch.long, device=queries.device)
    dist[..., :k] = d2s[..., :k]
    out[..., :k] = idx[..., :k]
    return dist, out


def inverse_distance_weights(dist2: torch.Tensor) -> torch.Tensor:
    """(..., 3) squared distances -> (..., 3) weights ``(1/max(d2, 1e-10)) / sum``."""
    inv = 1.0 / torch.clamp_min(dist2, 1e-10)
    norm = (inv[..., 0] + inv[..., 1]) + inv[..., 2]
    return inv / norm[..., None]


def three_interpolate(points: torch.Tensor, idx: torch.Tensor, weight: torch.Tensor) -> torch.Tensor:
    """(B, M, C) features, (B, N, 3) int64, (B, N, 3) -> (B, N, C) weighted sums of three features."""
    b, n, _ = idx.shape
    g = gather_points(points, idx.reshape(b, n * 3)).reshape(b, n, 3, points.shape[-1])
    w = weight[..., None]
    return (g[:, :, 0] * w[:, :, 0] + g[:, :, 1] * w[:, :, 1]) + g[:, :, 2] * w[:, :, 2]
