"""Gripper checks: the box gripper's poses, its clearance of the support plane, collisions with the cloud.

Every candidate is checked against a coarse subset of the obstacle points
(:func:`coarse_collision_free`); the best ones then have their jaws re-placed on a denser subset
and are checked again there (:func:`exact_checks`). Grasp frame columns ``[b, a x b, a]``, the
gripper base at ``c + (w/2) b - base_to_contact_m a``; metres.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray
from scipy.spatial import cKDTree

from byogg.grasp.antipodal.config import AntipodalConfig
from byogg.grasp.antipodal.stats import partial_tilt, vertex_slopes
from byogg.grasp.gripper import ParallelJawGripper, count_collisions, gripper_boxes, local_neighbourhoods
from byogg.grasp.surface import SupportPlane, voxel_groups, voxel_representatives

__all__ = [
    "boxes_clear_of_plane",
    "coarse_collision_free",
    "exact_checks",
    "jaw_vertices",
    "poses",
    "refine_jaws",
]


def coarse_collision_free(
    contacts: NDArray[np.float64],
    approaches: NDArray[np.float64],
    baselines: NDArray[np.float64],
    widths: NDArray[np.float64],
    obstacle: NDArray[np.float64],
    cfg: AntipodalConfig,
) -> NDArray[np.bool_]:
    """(N,) grasps whose fingers and palm hold at most ``collision_tolerance_points`` of a coarse
    subset of ``obstacle`` (one point per ``coarse_collision_voxel_m`` voxel; ``obstacle`` non-empty)."""
    g = cfg.gripper
    coarse = obstacle[voxel_representatives(obstacle, cfg.coarse_collision_voxel_m)]
    T = poses(contacts, approaches, baselines, widths, g.base_to_contact_m)
    return count_collisions(coarse, T, widths, g) <= cfg.collision_tolerance_points


def exact_checks(
    contacts: NDArray[np.float64],
    approaches: NDArray[np.float64],
    baselines: NDArray[np.float64],
    widths: NDArray[np.float64],
    obstacle: NDArray[np.float64],
    plane: SupportPlane | None,
    cfg: AntipodalConfig,
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.bool_], int]:
    """The jaws re-placed on the dense obstacles, and which grasps pass there.

    On one obstacle point per ``exact_collision_voxel_m`` voxel (a close-up cloud is far denser
    than the gripper needs; each point counts for the points of its voxel): the jaws are
    re-placed (:func:`refine_jaws`), the pads must show no vertex or tilt beyond the friction
    cone (:func:`jaw_vertices`), the boxes (and the hand envelope) must clear the support plane
    by ``table_inlier_m``, and the gripper must hold at most ``collision_tolerance_points``.

    Returns:
        ``(contacts (N, 3), widths (N,), ok (N,), n_contour)``: the re-placed jaws, the grasps
        that pass, and how many passed the pad check.
    """
    g = cfg.gripper
    n = contacts.shape[0]
    if obstacle.shape[0]:
        keep, member = voxel_groups(obstacle, cfg.exact_collision_voxel_m)
        obstacle = obstacle[keep]
        obstacle_weight = np.bincount(member, minlength=keep.size)  # points each one stands for
        obstacle_tree = cKDTree(obstacle)
        contacts, widths = refine_jaws(obstacle, obstacle_tree, contacts, approaches, baselines, widths, cfg)
    T = poses(contacts, approaches, baselines, widths, g.base_to_contact_m)
    ok = np.ones(n, dtype=bool)
    if obstacle.shape[0]:  # no vertex across a pad, judged on the dense cloud
        noise = plane.noise_m if plane is not None else 0.0
        tol = 1.5 * noise + cfg.exact_collision_voxel_m
        vertex = jaw_vertices(obstacle, obstacle_tree, contacts, approaches, baselines, widths, cfg, tol)
        ok &= vertex <= cfg.friction_half_angle_rad
    n_contour = int(ok.sum())
    if plane is not None:
        ok &= boxes_clear_of_plane(T, widths, g, plane, cfg.table_inlier_m, cfg.hand_envelope_m)
    if obstacle.shape[0] and ok.any():
        hits = count_collisions(obstacle, T[ok], widths[ok], g, tree=obstacle_tree, weights=obstacle_weight)
        ok[np.flatnonzero(ok)] = hits <= cfg.collision_tolerance_points
    return contacts, widths, ok, n_contour


def poses(
    contacts: NDArray[np.float64],
    approaches: NDArray[np.float64],
    baselines: NDArray[np.float64],
    widths: NDArray[np.float64],
    base_to_contact_m: float,
) -> NDArray[np.float64]:
    """(N, 4, 4) gripper-base poses, columns ``[b, a x b, a]`` (the Contact-GraspNet pose, :meth:`byogg.types.GraspSet.poses`)."""
    n = contacts.shape[0]
    T = np.tile(np.eye(4), (n, 1, 1))
    T[:, :3, 0] = baselines
    T[:, :3, 1] = np.cross(approaches, baselines)
    T[:, :3, 2] = approaches
    T[:, :3, 3] = contacts + 0.5 * widths[:, None] * baselines - base_to_contact_m * approaches
    return T


def boxes_clear_of_plane(
    poses: NDArray[np.float64],
    widths: NDArray[np.float64],
    gripper: ParallelJawGripper,
    plane: SupportPlane,
    clearance_m: float,
    envelope_m: tuple[float, ...] = (),
) -> NDArray[np.bool_]:
    """True where every corner of the finger and palm boxes (and of the hand envelope, ``hand_envelope_m``) is at
    least ``clearance_m`` on the camera side of the plane."""
    boxes = gripper_boxes(gripper, widths)  # (N, 3, 2, 3)
    if envelope_m:
        hx, hy, z0, z1 = envelope_m
        c = gripper.base_to_contact_m
        env = np.broadcast_to(np.array([[-hx, -hy, c + z0], [hx, hy, c + z1]]), (boxes.shape[0], 1, 2, 3))
        boxes = np.concatenate([boxes, env], axis=1)
    # the height of a gripper-frame point c is w . c + n . t + d with w = R^T n: over a box's corners it is
    # lowest where each coordinate takes the end of its range that w weighs less
    w = np.einsum("nji,j->ni", poses[:, :3, :3], plane.normal)  # (N, 3)
    lowest = (boxes * w[:, None, None, :]).min(axis=2).sum(axis=2).min(axis=1)  # (N,)
    return lowest + (poses[:, :3, 3] @ plane.normal + plane.offset_m) >= clearance_m


def refine_jaws(
    points: NDArray[np.float64],
    tree: cKDTree,
    contacts: NDArray[np.float64],
    approaches: NDArray[np.float64],
    baselines: NDArray[np.float64],
    widths: NDArray[np.float64],
    cfg: AntipodalConfig,
    iterations: int = 1,
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Re-place the jaws against the full-resolution cloud (the sweep saw one point per voxel).

    Points of the finger slab within reach of the fingers (``|x| <= w/2 + thickness`` from the
    jaws' centre, finger depth range) widen the opening so that the fingers sit beyond them, as
    long as the object still fits; otherwise the grasp is left as it is (and the collision check
    decides).

    Returns:
        ``(contacts (N, 3), widths (N,))``.
    """
    g = cfg.gripper
    half_f = g.finger_width_m / 2
    flen = g.base_to_contact_m - g.finger_base_z_m
    tip = g.finger_tip_z_m - g.base_to_contact_m
    # the ball around the middle of the fingers' depth range holding the finger slab
    radius = math.sqrt((g.max_width_m / 2 + g.finger_thickness_m) ** 2 + half_f**2 + ((flen + tip) / 2) ** 2)
    R = np.stack([baselines, np.cross(approaches, baselines), approaches], axis=2)  # columns b, a x b, a
    contacts, widths = contacts.copy(), widths.copy()
    for _ in range(iterations):
        mid = contacts + 0.5 * widths[:, None] * baselines
        ball = mid - 0.5 * (flen - tip) * approaches
        for ids, local, real in local_neighbourhoods(points, tree, ball, radius, mid, R):
            k, m, _ = local.shape
            cand = np.flatnonzero(real & (np.abs(local[..., 1]) <= half_f))  # the finger slab first
            owner = cand // m
            x, z = local.reshape(-1, 3)[cand, 0], local.reshape(-1, 3)[cand, 2]
            reach = 0.5 * widths[ids][owner] + g.finger_thickness_m
            sel_pts = (z >= -flen) & (z <= tip) & (np.abs(x) <= reach)
            owner, x = owner[sel_pts], x[sel_pts]
            lo = np.full(k, np.inf)
            hi = np.full(k, -np.inf)
            np.minimum.at(lo, owner, x)
            np.maximum.at(hi, owner, x)
            span = hi - lo
            fit = np.isfinite(span) & (span <= g.max_width_m - 2 * cfg.min_clearance_m)
            w_new = np.minimum(span + cfg.extra_opening_m, g.max_width_m)
            xc = 0.5 * (lo + hi)
            sel = ids[fit]
            contacts[sel] = mid[sel] + (xc[fit] - 0.5 * w_new[fit])[:, None] * baselines[sel]
            widths[sel] = w_new[fit]
    return contacts, widths


def jaw_vertices(
    points: NDArray[np.float64],
    tree: cKDTree,
    contacts: NDArray[np.float64],
    approaches: NDArray[np.float64],
    baselines: NDArray[np.float64],
    widths: NDArray[np.float64],
    cfg: AntipodalConfig,
    tol_m: float,
) -> NDArray[np.float64]:
    """Per grasp, the worse of its jaws' vertices or tilts across the pad, on the dense cloud (0: none).

    For each jaw, the extreme (toward the jaw) of the points between the jaws in each of
    ``2 * contour_bins`` bins across the pad; a vertex (an edge across the pad: a box squeezed
    along its diagonal) rises toward its highest bin from both sides: the angle is the smaller
    of the two sides' least-squares slopes, where both rise by more than ``tol_m`` over half the
    pad. Jaws with fewer than 3 occupied bins on either side (a sparse cloud) are not judged.
    The tilt is ``atan`` of the partial slope across the pad of the plane through the points
    within 3 mm of the jaw's extreme, the depth along ``a`` held (at least 8 points). The sweep
    sees one point per voxel, too few to tell a vertex from a face.
    """
    g = cfg.gripper
    half_f = g.finger_width_m / 2
    flen = g.base_to_contact_m - g.finger_base_z_m
    tip = g.finger_tip_z_m - g.base_to_contact_m
    radius = math.sqrt((g.max_width_m / 2 + g.finger_thickness_m) ** 2 + half_f**2 + ((flen + tip) / 2) ** 2)
    R = np.stack([baselines, np.cross(approaches, baselines), approaches], axis=2)
    mid = contacts + 0.5 * widths[:, None] * baselines
    ball = mid - 0.5 * (flen - tip) * approaches
    nyb = 2 * cfg.contour_bins
    yc = (np.arange(nyb) + 0.5) * (2 * half_f / nyb) - half_f
    out = np.zeros(contacts.shape[0])
    for ids, local, real in local_neighbourhoods(points, tree, ball, radius, mid, R):
        k, m, _ = local.shape
        cand = np.flatnonzero(real & (np.abs(local[..., 1]) <= half_f))
        owner = cand // m
        p = local.reshape(-1, 3)[cand]
        x, y, z = p[:, 0], p[:, 1], p[:, 2]
        between = (z >= -flen) & (z <= tip) & (np.abs(x) <= 0.5 * widths[ids][owner])
        yb = np.clip(np.floor((y + half_f) / (2 * half_f / nyb)).astype(np.int64), 0, nyb - 1)
        worst = np.zeros(k)
        for side in (1.0, -1.0):
            sel = between & (side * x > 0)
            ext = np.full(k * nyb, -np.inf)
            np.maximum.at(ext, owner[sel] * nyb + yb[sel], side * x[sel])
            worst = np.maximum(worst, vertex_slopes(ext.reshape(k, nyb), yc, tol_m))
            # the tilt across the pad at fixed depth: the partial slope of the points at the jaw
            top = np.full(k, -np.inf)
            np.maximum.at(top, owner[sel], side * x[sel])
            near = sel & (side * x >= top[owner] - 0.003)
            tilt = partial_tilt(side * x, y, z, owner, near, k, min_count=8)
            worst = np.maximum(worst, tilt)
        out[ids] = worst
    return out
