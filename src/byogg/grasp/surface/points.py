"""Point-set helpers: PCA normals, Euclidean clusters, voxel and farthest-point subsampling.

Camera frame (OpenCV: x right, y down, z forward), the camera centre at the origin, metres.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components as _cc
from scipy.spatial import cKDTree

__all__ = [
    "warm_imports",
    "estimate_normals",
    "connected_components",
    "voxel_representatives",
    "voxel_groups",
    "farthest_point_indices",
]


def warm_imports() -> None:
    """Nothing to do: the SciPy modules of :mod:`byogg.grasp.surface` are imported with it (kept for callers)."""


def estimate_normals(
    points_m: NDArray[np.floating],
    tree: cKDTree,
    *,
    k: int = 16,
    query_idx: NDArray[np.int64] | None = None,
    workers: int = 1,
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """PCA normals over the k nearest neighbours, oriented toward the camera at the origin.

    Args:
        points_m: (N, 3) cloud, camera frame, metres (the points ``tree`` was built on).
        tree: ``cKDTree(points_m)``.
        k: neighbours per point (the point itself included).
        query_idx: (Q,) indices of the points whose normals are wanted (default: all).
        workers: threads for the kd-tree query (-1 = all cores).

    Returns:
        ``(normals (Q, 3), curvature (Q,))``: unit normals (eigenvector of the smallest
        eigenvalue of the neighbourhood covariance) and the surface variation
        ``l0 / (l0 + l1 + l2)`` in [0, 1/3] (0 = flat).
    """
    pts = np.asarray(points_m, dtype=np.float64)
    q = pts if query_idx is None else pts[query_idx]
    if q.shape[0] == 0:
        return np.zeros((0, 3)), np.zeros(0)
    kk = int(min(k, pts.shape[0]))
    _, nn = tree.query(q, k=kk, workers=workers)
    nn = np.asarray(nn).reshape(q.shape[0], kk)
    nb = pts[nn]  # (Q, k, 3)
    nb = nb - nb.mean(axis=1, keepdims=True)
    cov = np.einsum("qki,qkj->qij", nb, nb) / kk
    evals, evecs = np.linalg.eigh(cov)
    normals = evecs[:, :, 0]
    flip = np.einsum("qi,qi->q", normals, q) > 0  # should point to the origin: n . (0 - p) >= 0
    normals[flip] *= -1.0
    curvature = evals[:, 0] / np.maximum(evals.sum(axis=1), 1e-18)
    return normals, curvature


def connected_components(points_m: NDArray[np.floating], link_m: float) -> tuple[NDArray[np.int64], int]:
    """Euclidean clusters: points closer than ``link_m`` (directly or through others) share a label.

    Args:
        points_m: (N, 3) points, metres.
        link_m: linking distance, metres.

    Returns:
        ``(labels (N,), count)``: labels in [0, count), ordered by first appearance.
    """
    pts = np.asarray(points_m, dtype=np.float64)
    n = pts.shape[0]
    if n == 0:
        return np.zeros(0, dtype=np.int64), 0
    pairs = cKDTree(pts).query_pairs(link_m, output_type="ndarray")
    graph = coo_matrix((np.ones(pairs.shape[0], dtype=bool), (pairs[:, 0], pairs[:, 1])), shape=(n, n))
    count, labels = _cc(graph, directed=False)
    return labels.astype(np.int64), int(count)


def voxel_representatives(points_m: NDArray[np.floating], voxel_m: float) -> NDArray[np.int64]:
    """One point per occupied voxel (the first one in input order).

    Args:
        points_m: (N, 3) points, metres.
        voxel_m: voxel edge, metres.

    Returns:
        (V,) sorted indices into ``points_m``.
    """
    pts = np.asarray(points_m, dtype=np.float64)
    if pts.shape[0] == 0:
        return np.zeros(0, dtype=np.int64)
    keys = np.floor((pts - pts.min(axis=0)) / voxel_m).astype(np.int64)
    dims = keys.max(axis=0) + 1
    flat = (keys[:, 0] * dims[1] + keys[:, 1]) * dims[2] + keys[:, 2]
    _, first = np.unique(flat, return_index=True)
    return np.sort(first).astype(np.int64)


def voxel_groups(
    points_m: NDArray[np.floating], voxel_m: float
) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
    """:func:`voxel_representatives` and, for every point, the position of its voxel's representative.

    Returns:
        ``(representatives (V,), group (N,))`` with ``representatives[group[i]]`` in the voxel of point ``i``.
    """
    pts = np.asarray(points_m, dtype=np.float64)
    if pts.shape[0] == 0:
        return np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64)
    keys = np.floor((pts - pts.min(axis=0)) / voxel_m).astype(np.int64)
    dims = keys.max(axis=0) + 1
    flat = (keys[:, 0] * dims[1] + keys[:, 1]) * dims[2] + keys[:, 2]
    _, first, inverse = np.unique(flat, return_index=True, return_inverse=True)
    order = np.argsort(first)  # representatives in input order (as voxel_representatives)
    rank = np.empty_like(order)
    rank[order] = np.arange(order.size)
    return first[order].astype(np.int64), rank[inverse.reshape(-1)].astype(np.int64)


def farthest_point_indices(points_m: NDArray[np.floating], k: int, *, start: int = 0) -> NDArray[np.int64]:
    """Greedy farthest-point sampling.

    Args:
        points_m: (N, 3) points.
        k: number wanted (at most N are returned).
        start: index of the first point.

    Returns:
        (min(k, N),) int64 indices in selection order.
    """
    pts = np.asarray(points_m, dtype=np.float64)
    n = pts.shape[0]
    k = int(min(k, n))
    if k <= 0:
        return np.zeros(0, dtype=np.int64)
    out = np.empty(k, dtype=np.int64)
    out[0] = start
    sq = np.einsum("ij,ij->i", pts, pts)
    d2 = sq - 2.0 * (pts @ pts[start]) + sq[start]
    for i in range(1, k):
        j = int(np.argmax(d2))
        out[i] = j
        np.minimum(d2, sq - 2.0 * (pts @ pts[j]) + sq[j], out=d2)
    return out
