"""The observed scene: the support plane, the objects and their surfaces, what the camera saw.

Camera frame (OpenCV: x right, y down, z forward), the camera centre at the origin, metres.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy.spatial import cKDTree

from byogg.grasp.antipodal.config import AntipodalConfig
from byogg.grasp.surface import (
    DepthBuffer,
    PlanePatch,
    SupportPlane,
    connected_components,
    estimate_normals,
    field_of_view,
    find_planes,
    near_view_edge,
    symmetric_completion,
    voxel_groups,
    voxel_representatives,
)

__all__ = ["ObjectSurfaces", "View", "object_surfaces", "observed_first", "segment"]


def segment(
    pts: NDArray[np.float64], cfg: AntipodalConfig, rng: np.random.Generator
) -> tuple[SupportPlane | None, NDArray[np.bool_], NDArray[np.bool_]]:
    """Support plane, object points and obstacle points of the cloud.

    Planes are found in turn by RANSAC on a ``plane_voxel_m`` subsample. The support is the
    large plane objects stand on (:func:`_support`). Objects are the points above it (by more
    than ``table_clearance_m``) over its footprint and off the other large planes (walls,
    shelves); obstacles are all the points more than ``table_inlier_m`` above it. Without a
    support (or with ``table_ransac_iterations = 0``) every point is both.

    Returns:
        ``(plane or None, is_object (N,), is_obstacle (N,))``.
    """
    n = pts.shape[0]
    if cfg.table_ransac_iterations == 0:
        return None, np.ones(n, dtype=bool), np.ones(n, dtype=bool)
    sub = pts[voxel_representatives(pts, cfg.plane_voxel_m)]
    patches = find_planes(
        sub,
        rng=rng,
        inlier_m=cfg.table_inlier_m,
        iterations=cfg.table_ransac_iterations,
        max_planes=1 + cfg.max_environment_planes,
        min_inliers=max(3, cfg.min_cloud_points),
        hull_min_area_m2=cfg.table_min_area_m2,
    )
    support = _support(patches, sub, cfg)
    if support is not None:
        sd = support.plane.signed_distance(pts)
        is_obj = (sd > cfg.table_clearance_m) & support.over_footprint(pts, cfg.footprint_margin_m)
        obstacle = sd > cfg.table_inlier_m
    else:
        is_obj = np.ones(n, dtype=bool)
        obstacle = np.ones(n, dtype=bool)
    for p in patches:  # walls, shelves: obstacles, never objects
        if (
            p is support
            or p.area_m2 < cfg.environment_min_area_m2
            or p.extent_m < cfg.environment_min_extent_m
        ):
            continue
        near = np.abs(p.plane.signed_distance(pts)) <= cfg.table_clearance_m
        near[near] = p.on_patch(pts[near])
        is_obj &= ~near
    plane = None if support is None else support.plane
    return plane, is_obj, obstacle


def _support(patches: list[PlanePatch], sub: NDArray[np.float64], cfg: AntipodalConfig) -> PlanePatch | None:
    """The support among the planes' patches: a large patch that objects stand on (None: none qualifies).

    Among the patches covering at least ``table_min_area_m2`` and spreading over
    ``table_min_extent_m``, the one with the largest ``footprint area x (1 + band points / 5) x
    (1 + max(0, -n_y))``: the band points are the subsample points between ``table_clearance_m``
    and ``support_band_m`` above it, over its footprint (an object's face or a wall has none or
    few), and ``n_y`` the image-vertical component of its normal (a table below a camera held
    upright points up, ``n_y < 0``).
    """
    support, best = None, -1.0
    for p in patches:
        if p.footprint_area_m2 < cfg.table_min_area_m2 or p.extent_m < cfg.table_min_extent_m:
            continue
        sd = p.plane.signed_distance(sub)
        band = (sd > cfg.table_clearance_m) & (sd < cfg.support_band_m)
        n_band = int(p.over_footprint(sub[band], cfg.footprint_margin_m).sum()) if band.any() else 0
        score = p.footprint_area_m2 * (1.0 + n_band / 5.0) * (1.0 + max(0.0, -float(p.plane.normal[1])))
        if score > best:
            support, best = p, score
    return support


@dataclass(frozen=True, slots=True)
class View:
    """What the camera saw, for the plausibility tests: the cloud's kd-tree, depth buffer and field of view."""

    tree: cKDTree
    depth_buffer: DepthBuffer
    fov: NDArray[np.float64]

    @staticmethod
    def of(pts: NDArray[np.float64]) -> View:
        return View(tree=cKDTree(pts), depth_buffer=DepthBuffer(pts), fov=field_of_view(pts))


@dataclass(frozen=True, slots=True)
class ObjectSurfaces:
    """The object points the sweep works on, observed first, then the completed hidden backs.

    Attributes:
        points_m: (P, 3) one object point per ``voxel_m`` voxel, then the completed points.
        normals: (P, 3) their outward unit normals.
        curvature: (P,) surface variation of the PCA (a completed point: its source's).
        labels: (P,) object (cluster) of each point; -1: too small to be grasped.
        n_observed: the first ``n_observed`` points are observed (seeds lie on them only).
        obstacle_m: (O, 3) obstacle points, the completed ones included.
    """

    points_m: NDArray[np.float64]
    normals: NDArray[np.float64]
    curvature: NDArray[np.float64]
    labels: NDArray[np.int64]
    n_observed: int
    obstacle_m: NDArray[np.float64]


def object_surfaces(
    pts: NDArray[np.float64],
    obj_idx: NDArray[np.int64],
    obstacle_m: NDArray[np.float64],
    plane: SupportPlane | None,
    view: View,
    cfg: AntipodalConfig,
) -> ObjectSurfaces:
    """Voxel-subsampled object points, their normals and clusters, and their completed hidden backs.

    Normals come from PCA over the ``normal_neighbors`` nearest points of the whole cloud; the
    clusters link points closer than ``cluster_link_m`` (fewer than ``min_cluster_points``: label
    -1). With a support plane and ``symmetric_completion``, each object's hidden back is
    completed (:func:`~byogg.grasp.surface.symmetric_completion`), less the points the camera
    has seen through; the completed points are appended to the surfaces and the obstacles.
    """
    rep_pos, rep_of = voxel_groups(pts[obj_idx], cfg.voxel_m)
    rep = obj_idx[rep_pos]
    sweep = pts[rep]
    normals, curvature = estimate_normals(
        pts, view.tree, k=cfg.normal_neighbors, query_idx=rep, workers=cfg.workers
    )
    labels, n_lab = connected_components(sweep, cfg.cluster_link_m)
    sizes = np.bincount(labels, minlength=n_lab)
    labels = np.where(sizes[labels] >= cfg.min_cluster_points, labels, -1)
    n_real = sweep.shape[0]
    if plane is not None and cfg.symmetric_completion:
        m_pts, m_nrm, m_src = symmetric_completion(
            sweep,
            normals,
            labels,
            plane,
            support_m=pts[obj_idx],
            support_labels=labels[rep_of],
            support_truncated=near_view_edge(pts[obj_idx], view.fov, cfg.view_edge_margin),
            depth_buffer=view.depth_buffer,
        )
        if m_pts.shape[0]:
            seen = view.depth_buffer.seen_through(m_pts, cfg.table_clearance_m)
            m_pts, m_nrm, m_src = m_pts[~seen], m_nrm[~seen], m_src[~seen]
            sweep = np.vstack([sweep, m_pts])
            normals = np.vstack([normals, m_nrm])
            curvature = np.concatenate([curvature, curvature[m_src]])
            labels = np.concatenate([labels, labels[m_src]])
            obstacle_m = np.vstack([obstacle_m, m_pts])
    return ObjectSurfaces(
        points_m=sweep,
        normals=normals,
        curvature=curvature,
        labels=labels,
        n_observed=n_real,
        obstacle_m=obstacle_m,
    )


def observed_first(
    contacts: NDArray[np.float64],
    baselines: NDArray[np.float64],
    widths: NDArray[np.float64],
    view: View,
    cfg: AntipodalConfig,
) -> NDArray[np.bool_]:
    """Make the contact point the observed one; which grasps are plausible.

    Contact-GraspNet's contacts lie on the cloud: where the far jaw's contact is nearer to an
    observed point, the jaws are swapped (``contacts`` and ``baselines`` are modified in
    place; the pose is the same grasp turned half a turn about the approach). A grasp is
    plausible if one contact lies within ``max_observed_contact_m`` of an observed point
    (never a grasp on completed geometry only), both contacts are inside the field of view,
    and the middle of the closing region is not where the camera saw through.

    Returns:
        (N,) bool.
    """
    far = contacts + widths[:, None] * baselines
    d_near, _ = view.tree.query(contacts, workers=cfg.workers)
    d_far, _ = view.tree.query(far, workers=cfg.workers)
    swap = d_far < d_near
    contacts[swap], far[swap] = far[swap], contacts[swap].copy()
    baselines[swap] = -baselines[swap]
    observed = np.minimum(d_near, d_far) <= cfg.max_observed_contact_m
    inside = ~near_view_edge(contacts, view.fov, 0.0) & ~near_view_edge(far, view.fov, 0.0)
    filled = ~view.depth_buffer.seen_through(
        contacts + 0.5 * widths[:, None] * baselines, cfg.table_clearance_m
    )
    return observed & inside & filled
