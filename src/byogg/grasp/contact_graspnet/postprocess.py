"""Contact-GraspNet's inference steps around the network, in NumPy (``contact_grasp_estimator``, ``data``).

* :func:`regularize_count`: random subsample without replacement, or random duplication, to ``n`` points;
* :func:`to_network_frame`: OpenCV camera frame -> the network's frame (x and y negated) and mean centring;
* :func:`build_grasps`: the 4x4 grasps ``[b, a x b, a | c + (w/2) b - 0.1034 a]`` from the network's outputs,
  with ``w`` the width bin of the arg-max offset logit;
* :func:`select_grasps`: up to ``max_farthest_points`` contacts above ``first_threshold`` by farthest-point
  sampling (first the contact at index 0 of that subset, then the farthest by Euclidean distance), then the
  highest-confidence remaining contacts above ``second_threshold`` up to ``num_grasps``; the result is in
  ascending index order;
* :func:`segment_regions` / :func:`on_segment`: the per-segment mode (``--local_regions``, ``--filter_grasps``).

The reference drops a selection that is exactly ``[0]`` (its ``np.any`` test of the index array); here it is
kept.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray
from scipy.spatial import cKDTree

__all__ = [
    "regularize_count",
    "to_network_frame",
    "FLIP",
    "build_grasps",
    "farthest_points",
    "select_grasps",
    "reject_median_outliers",
    "segment_regions",
    "on_segment",
]

FLIP = np.array([-1.0, -1.0, 1.0])
"""OpenCV camera frame <-> the network's frame (x left, y up, z forward): negate x and y (a half turn about z)."""


def regularize_count(points: NDArray[np.floating], n: int, rng: np.random.Generator) -> NDArray[np.int64]:
    """Indices of ``n`` points: a random subset without replacement, or all points then random repeats."""
    m = points.shape[0]
    if m > n:
        return rng.choice(m, size=n, replace=False)
    extra = rng.integers(0, m, n - m) if n > m else np.zeros(0, dtype=np.int64)
    return np.concatenate([np.arange(m), extra])


def to_network_frame(points_cam: NDArray[np.floating]) -> tuple[NDArray[np.float32], NDArray[np.float32]]:
    """(N, 3) OpenCV points -> (centred network-frame points, their mean in the network frame), float32 as the reference."""
    p = np.asarray(points_cam, dtype=np.float32) * FLIP.astype(np.float32)
    mean = p.mean(axis=0)
    return p - mean, mean


def build_grasps(
    approach: NDArray[np.floating], baseline: NDArray[np.floating], contacts: NDArray[np.floating], widths: NDArray[np.floating],
    base_to_contact_m: float = 0.1034,
) -> NDArray[np.float64]:
    """(N, 3) x3 and (N,) -> (N, 4, 4) ``build_6d_grasp`` poses in the frame of the inputs."""
    a = np.asarray(approach, dtype=np.float64)
    b = np.asarray(baseline, dtype=np.float64)
    T = np.tile(np.eye(4), (a.shape[0], 1, 1))
    T[:, :3, 0] = b
    T[:, :3, 1] = np.cross(a, b)
    T[:, :3, 2] = a
    T[:, :3, 3] = np.asarray(contacts, dtype=np.float64) + 0.5 * np.asarray(widths, dtype=np.float64)[:, None] * b - base_to_contact_m * a
    return T


def farthest_points(points: NDArray[np.floating], k: int) -> NDArray[np.int64]:
    """Farthest-point sampling of the selection step: start at index 0, Euclidean distances in float32.

    Returns all indices when ``k >= len(points)``.
    """
    n = points.shape[0]
    if k >= n:
        return np.arange(n)
    p = np.asarray(points, dtype=np.float32)
    dist = np.full(n, 1e7, dtype=np.float32)
    out = np.empty(k, dtype=np.int64)
    for i in range(k):
        j = int(np.argmax(dist))
        out[i] = j
        dist = np.minimum(dist, np.sqrt(np.sum(np.square(p - p[j]), axis=-1)))
    return out


def select_grasps(
    contacts: NDArray[np.floating],
    scores: NDArray[np.floating],
    *,
    max_farthest_points: int = 150,
    num_grasps: int = 200,
    first_threshold: float = 0.23,
    second_threshold: float = 0.19,
) -> NDArray[np.int64]:
    """Indices (ascending) of the selected contacts; ``contacts`` (N, 3), ``scores`` (N,)."""
    s = np.asarray(scores).reshape(-1)
    above = np.flatnonzero(s > first_threshold)
    chosen = above[farthest_points(np.asarray(contacts)[above], min(max_farthest_points, above.size))]
    order = np.argsort(s)[::-1]
    rest = order[~np.isin(order, chosen)][: max(num_grasps - chosen.size, 0)]
    return np.union1d(chosen, rest[s[rest] > second_threshold]).astype(np.int64)


def reject_median_outliers(points: NDArray[np.floating], m: float = 0.4) -> NDArray[np.floating]:
    """Points whose L1 distance to the per-axis median is below ``m`` metres."""
    d = np.abs(points - np.median(points, axis=0, keepdims=True)).sum(axis=1)
    return points[d < m]


def segment_regions(
    points: NDArray[np.floating], segment: NDArray[np.floating], *, min_size_m: float = 0.3, max_size_m: float = 0.6
) -> tuple[NDArray[np.bool_], NDArray[np.floating]]:
    """The cube around a segment that ``--local_regions`` predicts in.

    The segment's outliers are rejected (:func:`reject_median_outliers`); the cube is centred on the rest's
    bounding box with side ``clip(2 * largest extent, min_size_m, max_size_m)``.

    Returns:
        ``(mask over points strictly inside the cube, the outlier-free segment)``; an empty mask when the
        segment has no inlier.
    """
    seg = reject_median_outliers(np.asarray(segment))
    if seg.shape[0] == 0:
        return np.zeros(points.shape[0], dtype=bool), seg
    lo, hi = seg.min(axis=0), seg.max(axis=0)
    centre = lo + (hi - lo) / 2
    size = min(max(float(np.max(hi - lo)) * 2, min_size_m), max_size_m)
    inside = np.all(points > centre - size / 2, axis=1) & np.all(points < centre + size / 2, axis=1)
    return inside, seg


def on_segment(contacts: NDArray[np.floating], segment: NDArray[np.floating], threshold_m: float = 1e-4) -> NDArray[np.int64]:
    """Indices of the contacts closer than ``threshold_m`` to a segment point (``--filter_grasps``)."""
    if contacts.shape[0] == 0 or segment.shape[0] == 0:
        return np.zeros(0, dtype=np.int64)
    d, _ = cKDTree(np.asarray(segment, dtype=np.float64)).query(np.asarray(contacts, dtype=np.float64), k=1)
    return np.flatnonzero(d < threshold_m)
