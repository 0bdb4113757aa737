"""Planes of a cloud: the support (a table) and other large planes, with their patches and footprints.

Camera frame (OpenCV: x right, y down, z forward), the camera centre at the origin, metres. A
plane ``n . p + d = 0`` has ``n`` unit and oriented toward the camera (``d > 0``). In-plane
coordinates ``(u, v)`` are the dot products with its axes (:meth:`PlanePatch.in_plane`), so the
camera's foot point on a plane is ``(0, 0)``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy import ndimage
from scipy.spatial import ConvexHull, QhullError

__all__ = ["SupportPlane", "fit_support_plane", "plane_axes", "PlanePatch", "plane_patch", "find_planes"]


@dataclass(frozen=True, slots=True)
class SupportPlane:
    """A plane ``n . p + d = 0`` with ``n`` unit and oriented toward the camera (``d > 0``).

    Attributes:
        normal: (3,) unit normal, pointing to the camera side.
        offset_m: ``d``; the signed distance of a point is ``n . p + d`` (> 0 on the camera side).
        inlier_fraction: fraction of the cloud within the inlier threshold.
        extent_m: spread of the inliers in the plane (the larger of the 2-98 % ranges).
        noise_m: robust standard deviation of the inliers' distances to the plane (1.4826 MAD),
            an estimate of the depth noise of the cloud.
    """

    normal: NDArray[np.float64]
    offset_m: float
    inlier_fraction: float
    extent_m: float
    noise_m: float = 0.0

    def signed_distance(self, points_m: NDArray[np.floating]) -> NDArray[np.float64]:
        """(N,) signed distances in metres, positive on the camera side."""
        return np.asarray(points_m, dtype=np.float64) @ self.normal + self.offset_m


def fit_support_plane(
    points_m: NDArray[np.floating],
    *,
    rng: np.random.Generator,
    inlier_m: float = 0.01,
    iterations: int = 128,
    sample_size: int = 3000,
) -> SupportPlane | None:
    """Dominant plane of the cloud by RANSAC, refined by least squares on its inliers.

    Hypotheses (three random points each) are scored on a random subsample of at most
    ``sample_size`` points, all at once; the best one is refined twice by SVD over the inliers
    of the whole cloud.

    Args:
        points_m: (N, 3) cloud, camera frame, metres.
        rng: random generator (hypotheses and subsample).
        inlier_m: inlier distance threshold, metres.
        iterations: number of hypotheses.
        sample_size: points used to score hypotheses.

    Returns:
        The plane, or None if the cloud has fewer than 3 points or is degenerate.
    """
    pts = np.asarray(points_m, dtype=np.float64)
    n = pts.shape[0]
    if n < 3:
        return None
    sub = pts if n <= sample_size else pts[rng.choice(n, size=sample_size, replace=False)]
    tri = sub[rng.integers(0, sub.shape[0], size=(iterations, 3))]  # (I, 3, 3)
    nrm = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    norm = np.linalg.norm(nrm, axis=1)
    ok = norm > 1e-9
    if not ok.any():
        return None
    nrm = nrm[ok] / norm[ok, None]
    off = -np.einsum("ij,ij->i", nrm, tri[ok, 0])
    counts = (np.abs(sub @ nrm.T + off) < inlier_m).sum(axis=0)
    best = int(np.argmax(counts))
    normal, d = nrm[best], float(off[best])
    inl = np.zeros(n, dtype=bool)
    for _ in range(2):
        inl = np.abs(pts @ normal + d) < inlier_m
        if inl.sum() < 3:
            return None
        c = pts[inl].mean(axis=0)
        _, _, vt = np.linalg.svd(pts[inl] - c, full_matrices=False)
        normal = vt[2]
        d = -float(normal @ c)
    if d < 0:  # orient toward the camera at the origin
        normal, d = -normal, -d
    inl = np.abs(pts @ normal + d) < inlier_m
    frac = float(inl.mean())
    # spread of the inliers in the plane
    u = np.cross(normal, [1.0, 0.0, 0.0] if abs(normal[0]) < 0.9 else [0.0, 1.0, 0.0])
    u /= np.linalg.norm(u)
    v = np.cross(normal, u)
    q = pts[inl]
    ranges = [np.subtract(*np.percentile(q @ e, [98, 2])) for e in (u, v)] if q.shape[0] else [0.0, 0.0]
    res = q @ normal + d
    noise = float(1.4826 * np.median(np.abs(res - np.median(res)))) if q.shape[0] else 0.0
    return SupportPlane(
        normal=normal, offset_m=d, inlier_fraction=frac, extent_m=float(max(ranges)), noise_m=noise
    )


def plane_axes(normal: NDArray[np.float64]) -> NDArray[np.float64]:
    """(2, 3) orthonormal in-plane axes ``u, v`` of a unit normal."""
    u = np.cross(normal, [1.0, 0.0, 0.0] if abs(normal[0]) < 0.9 else [0.0, 1.0, 0.0])
    u /= np.linalg.norm(u)
    return np.stack([u, np.cross(normal, u)])


@dataclass(frozen=True, slots=True)
class PlanePatch:
    """The connected patches of a plane's inliers, on a grid of square cells in the plane.

    A real table or wall is one large contiguous region; the face of an object (or a plane that
    merely cuts through several objects) is small or broken up. The patches also give the
    *footprint* of a support: the convex hull of its inliers, inside which objects stand.

    Attributes:
        plane: the plane.
        axes: (2, 3) in-plane unit axes ``u, v`` (the grid's).
        origin_uv_m: (2,) in-plane coordinates of the grid's corner.
        cell_m: grid cell.
        cells: (nu, nv) bool occupancy of the footprint's patches (8-connected cells holding inliers).
        area_m2: area of the largest patch's cells.
        footprint_area_m2: area of the footprint's cells (all its patches).
        extent_m: larger side of the patch along its principal axes (2-98 % of its inliers).
        width_m: smaller side, likewise.
        hull: (H, 3) half-planes ``a u + b v + c <= 0`` of the convex hull of the footprint's
            inliers, ``(a, b)`` unit; empty if the hull is degenerate.
    """

    plane: SupportPlane
    axes: NDArray[np.float64]
    origin_uv_m: NDArray[np.float64]
    cell_m: float
    cells: NDArray[np.bool_]
    area_m2: float
    footprint_area_m2: float
    extent_m: float
    width_m: float
    hull: NDArray[np.float64]

    def in_plane(self, points_m: NDArray[np.floating]) -> NDArray[np.float64]:
        """(N, 2) in-plane coordinates of points (their orthogonal projections), metres."""
        return np.asarray(points_m, dtype=np.float64) @ self.axes.T

    def over_footprint(self, points_m: NDArray[np.floating], margin_m: float) -> NDArray[np.bool_]:
        """(N,) whether each point projects inside the hull grown by ``margin_m`` (all False without a hull)."""
        if self.hull.shape[0] == 0:
            return np.zeros(len(points_m), dtype=bool)
        uv = self.in_plane(points_m)
        return np.all(uv @ self.hull[:, :2].T + self.hull[:, 2] <= margin_m, axis=1)

    def on_patch(self, points_m: NDArray[np.floating], *, grow_cells: int = 1) -> NDArray[np.bool_]:
        """(N,) whether each point projects onto a cell of the patch, grown by ``grow_cells`` cells."""
        cells = self.cells
        if grow_cells > 0:
            cells = np.pad(cells, grow_cells)
            cells = ndimage.binary_dilation(cells, structure=np.ones((3, 3), bool), iterations=grow_cells)
        ij = (
            np.floor((self.in_plane(points_m) - self.origin_uv_m) / self.cell_m).astype(np.int64) + grow_cells
        )
        ok = np.all((ij >= 0) & (ij < np.array(cells.shape)), axis=1)
        out = np.zeros(ij.shape[0], dtype=bool)
        out[ok] = cells[ij[ok, 0], ij[ok, 1]]
        return out


def plane_patch(
    points_m: NDArray[np.floating],
    plane: SupportPlane,
    *,
    inlier_m: float,
    cell_m: float = 0.02,
    min_part_cells: int = 4,
    min_part_fraction: float = 0.1,
    hull_min_area_m2: float = 0.0,
) -> PlanePatch | None:
    """The connected patches of ``plane``'s inliers among ``points_m`` (None without inliers).

    The area and extents are those of the largest patch; the cells and the hull (the footprint)
    also take in the other patches of at least ``min_part_cells`` cells and ``min_part_fraction``
    of the largest one.

    Args:
        points_m: (N, 3) cloud, metres.
        plane: the plane.
        inlier_m: distance to the plane of its inliers.
        cell_m: grid cell (8-connected cells form a patch).
        min_part_cells: smallest other patch of the footprint, in cells.
        min_part_fraction: smallest other patch of the footprint, relative to the largest.
        hull_min_area_m2: the hull is computed only when the footprint is at least this large
            (empty otherwise).
    """
    pts = np.asarray(points_m, dtype=np.float64)
    q = pts[np.abs(plane.signed_distance(pts)) <= inlier_m]
    if q.shape[0] == 0:
        return None
    axes = plane_axes(plane.normal)
    uv = q @ axes.T
    lo = uv.min(axis=0)
    ij = np.floor((uv - lo) / cell_m).astype(np.int64)
    grid = np.zeros(tuple(ij.max(axis=0) + 1), dtype=bool)
    grid[ij[:, 0], ij[:, 1]] = True
    labels, _ = ndimage.label(grid, structure=np.ones((3, 3), dtype=bool))
    sizes = np.bincount(labels.ravel())
    sizes[0] = 0
    big = int(np.argmax(sizes))
    # the footprint: the largest patch and the others of a comparable size (objects standing on
    # a table split its visible part into several patches)
    parts = np.flatnonzero(sizes >= max(min_part_cells, min_part_fraction * sizes[big]))
    keep = np.zeros(sizes.size, dtype=bool)
    keep[parts] = True
    keep[big] = True
    cells = keep[labels]
    lab_q = labels[ij[:, 0], ij[:, 1]]
    foot = uv[keep[lab_q]]
    member = uv[lab_q == big]
    c = member - member.mean(axis=0)
    if member.shape[0] >= 2:
        _, _, vt = np.linalg.svd(c, full_matrices=False)
        pr = c @ vt.T
        span = np.percentile(pr, 98, axis=0) - np.percentile(pr, 2, axis=0)
    else:
        span = np.zeros(2)
    hull = np.zeros((0, 3))
    if foot.shape[0] >= 3 and sizes[keep].sum() * cell_m**2 >= hull_min_area_m2:
        try:
            hull = ConvexHull(foot).equations
        except (QhullError, ValueError):
            hull = np.zeros((0, 3))
    return PlanePatch(
        plane=plane,
        axes=axes,
        origin_uv_m=lo,
        cell_m=float(cell_m),
        cells=cells,
        area_m2=float(sizes[big] * cell_m**2),
        footprint_area_m2=float(sizes[keep].sum() * cell_m**2),
        extent_m=float(max(span)),
        width_m=float(min(span)),
        hull=hull,
    )


def find_planes(
    points_m: NDArray[np.floating],
    *,
    rng: np.random.Generator,
    inlier_m: float = 0.01,
    iterations: int = 128,
    max_planes: int = 3,
    min_inliers: int = 50,
    cell_m: float = 0.02,
    hull_min_area_m2: float = 0.0,
) -> list[PlanePatch]:
    """Sequential RANSAC: the dominant plane, then the dominant plane of the rest, and so on.

    Args:
        points_m: (N, 3) cloud, metres (a voxel subsample keeps it fast and its density even).
        rng: random generator.
        inlier_m: inlier threshold.
        iterations: RANSAC hypotheses per plane.
        max_planes: most planes returned.
        min_inliers: a plane needs at least this many inliers among the remaining points.
        cell_m: grid cell of the patches.
        hull_min_area_m2: patches smaller than this get no hull (:func:`plane_patch`).

    Returns:
        The planes' patches in the order found (each plane's inliers are removed before the next
        fit; a plane found again, within 5 deg and its inlier band, is merged into the first).
    """
    pts = np.asarray(points_m, dtype=np.float64)
    rest = np.ones(pts.shape[0], dtype=bool)
    out: list[PlanePatch] = []
    for _ in range(max_planes):
        idx = np.flatnonzero(rest)
        if idx.size < max(min_inliers, 3):
            break
        plane = fit_support_plane(pts[idx], rng=rng, inlier_m=inlier_m, iterations=iterations)
        if plane is None:
            break
        inl = np.abs(plane.signed_distance(pts[idx])) < inlier_m
        if inl.sum() < min_inliers:
            break
        rest[idx[inl]] = False
        # the same plane again (a large table whose far part the first fit left out): merged
        for k, prev in enumerate(out):
            if abs(float(prev.plane.normal @ plane.normal)) > math.cos(math.radians(5.0)) and (
                np.abs(prev.plane.signed_distance(pts[idx[inl]])).mean() < 2 * inlier_m
            ):
                union = (np.abs(prev.plane.signed_distance(pts)) < 2 * inlier_m) & ~rest
                c = pts[union].mean(axis=0)
                normal = np.linalg.svd(pts[union] - c, full_matrices=False)[2][2]
                d = -float(normal @ c)
                if d < 0:
                    normal, d = -normal, -d
                merged = SupportPlane(
                    normal=normal,
                    offset_m=d,
                    inlier_fraction=prev.plane.inlier_fraction,
                    extent_m=prev.plane.extent_m,
                    noise_m=prev.plane.noise_m,
                )
                patch = plane_patch(
                    pts[union], merged, inlier_m=inlier_m, cell_m=cell_m, hull_min_area_m2=hull_min_area_m2
                )
                if patch is not None:
                    out[k] = patch
                break
        else:
            patch = plane_patch(
                pts[idx], plane, inlier_m=inlier_m, cell_m=cell_m, hull_min_area_m2=hull_min_area_m2
            )
            if patch is None:
                break
            out.append(patch)
    return out
