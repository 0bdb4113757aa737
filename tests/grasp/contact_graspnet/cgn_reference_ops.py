"""Brute-force NumPy versions of the original PointNet++ kernels, written from their loops, for the op tests.

They follow the kernels' control flow literally (the FPS kernel's 512 threads and its tree reduction, the
ball query's scan in index order, the 3-NN insertion), in float32, and share no code with
``byogg.grasp.contact_graspnet.ops``.
"""

from __future__ import annotations

import numpy as np

THREADS = 512


def fps(xyz: np.ndarray, m: int) -> np.ndarray:
    """(N, 3) float32 -> (m,) indices, as ``farthestpointsamplingKernel`` with 512 threads."""
    n = xyz.shape[0]
    idxs = np.zeros(m, dtype=np.int64)
    temp = np.full(n, 1e38, dtype=np.float32)
    rows = -(-n // THREADS)
    old = 0
    for j in range(1, m):
        x1, y1, z1 = xyz[old]
        dists = np.full(THREADS, -1.0, dtype=np.float32)
        dists_i = np.zeros(THREADS, dtype=np.int64)
        for r in range(rows):  # thread t visits k = t, t + 512, ... in this order
            k = np.arange(r * THREADS, min((r + 1) * THREADS, n))
            t = k - r * THREADS
            dx, dy, dz = xyz[k, 0] - x1, xyz[k, 1] - y1, xyz[k, 2] - z1
            d = (dx * dx + dy * dy) + dz * dz
            d2 = np.minimum(d, temp[k])
            temp[k] = d2
            better = d2 > dists[t]
            dists[t[better]] = d2[better]
            dists_i[t[better]] = k[better]
        u = 0
        while (1 << u) < THREADS:
            t = np.arange(THREADS >> (u + 1))
            i1, i2 = (t * 2) << u, (t * 2 + 1) << u
            take = dists[i1] < dists[i2]
            dists[i1[take]] = dists[i2[take]]
            dists_i[i1[take]] = dists_i[i2[take]]
            u += 1
        old = int(dists_i[0])
        idxs[j] = old
    return idxs


def ball_query(xyz: np.ndarray, centres: np.ndarray, radius: float, nsample: int) -> np.ndarray:
    """(N, 3), (M, 3) float32 -> (M, nsample), as ``query_ball_point_gpu`` (no hit: zeros)."""
    r = np.float32(radius)
    out = np.zeros((centres.shape[0], nsample), dtype=np.int64)
    for j, c in enumerate(centres):
        cnt = 0
        for k in range(xyz.shape[0]):
            if cnt == nsample:
                break
            dx, dy, dz = c[0] - xyz[k, 0], c[1] - xyz[k, 1], c[2] - xyz[k, 2]
            d = max(np.sqrt(np.float32(dx * dx + dy * dy) + np.float32(dz * dz)), np.float32(1e-20))
            if d < r:
                if cnt == 0:
                    out[j, :] = k
                out[j, cnt] = k
                cnt += 1
    return out


def three_nn(queries: np.ndarray, known: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(N, 3), (M, 3) float32 -> squared distances (N, 3) float32 and indices (N, 3), as ``threenn_cpu``."""
    n = queries.shape[0]
    dist = np.zeros((n, 3), dtype=np.float32)
    idx = np.zeros((n, 3), dtype=np.int64)
    for j in range(n):
        x1, y1, z1 = queries[j]
        best = [1e40, 1e40, 1e40]
        besti = [0, 0, 0]
        for k in range(known.shape[0]):
            dx, dy, dz = known[k, 0] - x1, known[k, 1] - y1, known[k, 2] - z1
            d = float((dx * dx + dy * dy) + dz * dz)
            if d < best[0]:
                best = [d, best[0], best[1]]
                besti = [k, besti[0], besti[1]]
            elif d < best[1]:
                best = [best[0], d, best[1]]
                besti = [besti[0], k, besti[1]]
            elif d < best[2]:
                best[2] = d
                besti[2] = k
        with np.errstate(over="ignore"):
            dist[j] = np.array(best, dtype=np.float64).astype(np.float32)
        idx[j] = besti
    return dist, idx


def interpolate(points: np.ndarray, dist2: np.ndarray, idx: np.ndarray) -> np.ndarray:
    """PointNet++ FP interpolation: weights ``1/max(d2, 1e-10)`` normalised, weighted sum of three features."""
    out = np.zeros((idx.shape[0], points.shape[1]), dtype=np.float64)
    for j in range(idx.shape[0]):
        inv = [1.0 / max(float(d), 1e-10) for d in dist2[j]]
        s = sum(inv)
        for q in range(3):
            out[j] += points[idx[j, q]].astype(np.float64) * (inv[q] / s)
    return out
