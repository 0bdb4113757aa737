"""Contact-GraspNet's selection of grasps: spread out first, then filled by score."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from byogg.grasp.surface import farthest_point_indices

__all__ = ["select_grasps"]


def select_grasps(
    contacts_m: NDArray[np.floating],
    scores: NDArray[np.floating],
    *,
    max_farthest_points: int,
    max_grasps: int,
    first_threshold: float,
    second_threshold: float,
) -> NDArray[np.int64]:
    """Contact-GraspNet's ``select_grasps``: spread first, then fill by score.

    Among grasps with ``score >= first_threshold`` pick up to ``max_farthest_points`` by
    farthest-point sampling over contact positions (starting from the best one), then add the
    highest-scoring remaining grasps with ``score >= second_threshold`` up to ``max_grasps``.

    Args:
        contacts_m: (N, 3) contact points.
        scores: (N,) scores.
        max_farthest_points: size of the farthest-point pick.
        max_grasps: total size.
        first_threshold: score threshold of the farthest-point pick.
        second_threshold: score threshold of the fill.

    Returns:
        (K,) distinct int64 indices, farthest-point picks first, then by decreasing score.
    """
    scores = np.asarray(scores, dtype=np.float64)
    first = np.flatnonzero(scores >= first_threshold)
    chosen: list[int] = []
    if first.size and max_farthest_points > 0:
        start = int(np.argmax(scores[first]))
        pick = farthest_point_indices(np.asarray(contacts_m)[first], max_farthest_points, start=start)
        chosen = first[pick].tolist()
    taken = np.zeros(scores.shape[0], dtype=bool)
    taken[chosen] = True
    rest = np.flatnonzero(~taken & (scores >= second_threshold))
    rest = rest[np.argsort(-scores[rest], kind="stable")]
    fill = rest[: max(0, max_grasps - len(chosen))]
    return np.concatenate([np.asarray(chosen, dtype=np.int64), fill.astype(np.int64)])
