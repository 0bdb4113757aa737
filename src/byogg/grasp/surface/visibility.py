"""What the camera saw: the field of view and free space along the viewing rays.

Camera frame (OpenCV: x right, y down, z forward), the camera centre at the origin, metres;
directions are normalised image coordinates ``(x/z, y/z)``.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray
from scipy import ndimage

__all__ = ["field_of_view", "near_view_edge", "DepthBuffer", "observed_free_space"]


def field_of_view(cloud_m: NDArray[np.floating]) -> NDArray[np.float64]:
    """``[x/z min, x/z max, y/z min, y/z max]`` of the observed points: the image borders, roughly.

    Args:
        cloud_m: (N, 3) observed points, camera frame (z forward), metres.
    """
    c = np.asarray(cloud_m, dtype=np.float64)
    c = c[c[:, 2] > 1e-6]
    if c.shape[0] == 0:
        return np.array([-np.inf, np.inf, -np.inf, np.inf])
    t = c[:, :2] / c[:, 2:3]
    return np.array([t[:, 0].min(), t[:, 0].max(), t[:, 1].min(), t[:, 1].max()])


def near_view_edge(
    points_m: NDArray[np.floating], fov: NDArray[np.float64], margin: float
) -> NDArray[np.bool_]:
    """(N,) whether points are within ``margin`` (in ``x/z``, ``y/z`` units) of, or outside, the field of view."""
    p = np.asarray(points_m, dtype=np.float64)
    z = np.maximum(p[:, 2], 1e-6)
    tx, ty = p[:, 0] / z, p[:, 1] / z
    return (
        (p[:, 2] <= 1e-6)
        | (tx <= fov[0] + margin)
        | (tx >= fov[1] - margin)
        | (ty <= fov[2] + margin)
        | (ty >= fov[3] - margin)
    )


class DepthBuffer:
    """The nearest observed depth per viewing direction, at two resolutions (free-space tests).

    The observed points are binned by direction (``x/z``, ``y/z``) in square cells, fine ones
    (``fine_cell``) and coarse ones (``coarse_cell``); each cell keeps the smallest ``z`` seen in
    it and its 8 neighbours.
    A point is *seen through* (it lies in observed free space) when the camera saw only farther
    surfaces in its direction: in its fine cell if that holds observations, else in its coarse
    cell. Cells without observations (outside the image, missing depth, not sampled) are
    unknown, never free.

    Args:
        cloud_m: (N, 3) observed points, camera frame (the camera at the origin, z forward), metres.
        fine_cell: fine cell size in normalised image coordinates (0.003 ~ 2 px at 610 px focal length).
        coarse_cell: coarse cell size.
    """

    def __init__(
        self, cloud_m: NDArray[np.floating], *, fine_cell: float = 0.003, coarse_cell: float = 0.008
    ) -> None:
        c = np.asarray(cloud_m, dtype=np.float64)
        self._c = c[c[:, 2] > 1e-6]
        self._grids = [self._grid(cell) for cell in (fine_cell, coarse_cell)]

    def _grid(self, cell: float) -> tuple[float, NDArray[np.int64], NDArray[np.int64], NDArray[np.float64]]:
        c = self._c
        if c.shape[0] == 0:
            return cell, np.zeros(2, np.int64), np.ones(2, np.int64), np.full(1, np.inf)
        ij = np.floor(c[:, :2] / c[:, 2:3] / cell).astype(np.int64)
        lo = ij.min(axis=0)
        ij -= lo
        shape = ij.max(axis=0) + 1
        zmin = np.full(int(shape[0] * shape[1]), np.inf)
        np.minimum.at(zmin, ij[:, 0] * shape[1] + ij[:, 1], c[:, 2])
        # a cell's evidence includes its 8 neighbours (the sampled cloud leaves holes)
        zmin = ndimage.minimum_filter(zmin.reshape(shape), size=3, mode="constant", cval=np.inf).ravel()
        return cell, lo, shape, zmin

    def nearest_depth(self, query_m: NDArray[np.floating]) -> NDArray[np.float64]:
        """(M,) nearest observed z in each query point's direction (fine cell, else coarse; inf: unknown)."""
        q = np.asarray(query_m, dtype=np.float64)
        out = np.full(q.shape[0], np.inf)
        front = np.flatnonzero(q[:, 2] > 1e-6)
        t = q[front, :2] / q[front, 2:3]
        todo = np.ones(front.size, dtype=bool)
        for cell, lo, shape, zmin in self._grids:
            ij = np.floor(t / cell).astype(np.int64) - lo
            inside = todo & np.all((ij >= 0) & (ij < shape), axis=1)
            z = np.full(front.size, np.inf)
            z[inside] = zmin[ij[inside, 0] * shape[1] + ij[inside, 1]]
            got = np.isfinite(z)
            out[front[got]] = z[got]
            todo &= ~got
        return out

    def seen_through(self, query_m: NDArray[np.floating], margin_m: float) -> NDArray[np.bool_]:
        """(M,) whether the camera saw farther than ``margin_m`` behind each query point (free space)."""
        q = np.asarray(query_m, dtype=np.float64)
        z = self.nearest_depth(q)
        return np.isfinite(z) & (q[:, 2] < z - margin_m)


def observed_free_space(
    query_m: NDArray[np.floating],
    cloud_m: NDArray[np.floating],
    *,
    cell_rad: float = 0.01,
    margin_m: float = 0.01,
) -> NDArray[np.bool_]:
    """Which query points the camera has seen through (one resolution; see :class:`DepthBuffer`).

    Args:
        query_m: (M, 3) points, camera frame (the camera at the origin, z forward), metres.
        cloud_m: (N, 3) observed points, same frame.
        cell_rad: cell size in normalised image coordinates (about radians near the axis).
        margin_m: depth margin.

    Returns:
        (M,) bool.
    """
    buf = DepthBuffer(cloud_m, fine_cell=cell_rad, coarse_cell=cell_rad)
    return buf.seen_through(query_m, margin_m)
