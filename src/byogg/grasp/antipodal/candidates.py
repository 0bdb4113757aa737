"""Grasp candidates: one per (seed, orientation) at its most promising depth, with its score.

Seeds on the objects' observed points (:func:`~byogg.grasp.antipodal.frames.seed_indices`),
orientations at each (:func:`~byogg.grasp.antipodal.frames.candidate_frames`), a coarse pass
that picks one depth per frame (:func:`~byogg.grasp.antipodal.sweep.coarse_best_depth`), the
exact sweep of the frames it keeps, their contacts (:mod:`~byogg.grasp.antipodal.contacts`),
and the score (:mod:`~byogg.grasp.antipodal.score`). A seed's frames see its own object only
(the others are obstacles, checked afterwards).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from byogg.grasp.antipodal.collisions import boxes_clear_of_plane, poses
from byogg.grasp.antipodal.config import AntipodalConfig
from byogg.grasp.antipodal.contacts import Jaw, classify_jaws
from byogg.grasp.antipodal.frames import Frames, candidate_frames, major_axes, seed_indices, unit
from byogg.grasp.antipodal.scene import ObjectSurfaces
from byogg.grasp.antipodal.score import antipodal_score, contact_quality, hold_qualities
from byogg.grasp.antipodal.sweep import (
    FrameEntries,
    JawRuns,
    SweepGeometry,
    coarse_best_depth,
    frame_entries,
    jaw_runs,
    slab_entries,
)
from byogg.grasp.surface import SupportPlane, voxel_representatives

__all__ = ["Candidates", "candidates"]


@dataclass(frozen=True, slots=True)
class Candidates:
    """Grasp candidates in the Contact-GraspNet representation (camera frame, metres), (K, ...) arrays."""

    contacts_m: NDArray[np.float64]  # (K, 3)
    approaches: NDArray[np.float64]  # (K, 3)
    baselines: NDArray[np.float64]  # (K, 3)
    widths_m: NDArray[np.float64]  # (K,)
    scores: NDArray[np.float64]  # (K,)

    def __len__(self) -> int:
        return int(self.scores.shape[0])

    def take(self, idx: NDArray[np.int64] | NDArray[np.bool_]) -> Candidates:
        """The candidates at ``idx`` (indices or a mask), as copies."""
        return Candidates(
            contacts_m=self.contacts_m[idx],
            approaches=self.approaches[idx],
            baselines=self.baselines[idx],
            widths_m=self.widths_m[idx],
            scores=self.scores[idx],
        )


def candidates(
    surf: ObjectSurfaces, plane: SupportPlane | None, cfg: AntipodalConfig, rng: np.random.Generator
) -> Candidates | None:
    """Jaw sweep: one candidate per (seed, orientation) at its most promising depth (None: none).

    Seeds lie on the observed points (the first ``surf.n_observed``), spread over each object in
    proportion to the square root of its size; the completed points are contacts, never seeds.
    """
    sweep, labels = surf.points_m, surf.labels
    if sweep.shape[0] < 3:
        return None
    geo = SweepGeometry.build(cfg)
    deltas = np.asarray(cfg.depth_steps_m)
    n_obs = surf.n_observed
    seeds = seed_indices(sweep[:n_obs], labels[:n_obs], cfg, rng)
    if seeds.size == 0:
        return None
    sp = sweep[seeds]
    major = None if plane is None else major_axes(sweep, labels, plane)[seeds]
    frames = candidate_frames(sp, surf.normals[seeds], plane, cfg, rng, major)
    if frames is None:
        return None
    so_f, j_f = _coarse_pass(sweep, labels, seeds, frames, geo, cfg, plane)
    if so_f.size == 0:
        return None
    exact = _exact_entries(sweep, labels, seeds, frames, so_f, j_f, geo, deltas)
    if exact is None:
        return None
    ent, so_f, j_f = exact
    A_o, B_o, _, _ = frames
    n_o = A_o.shape[1]
    seed_f, o_f = so_f // n_o, so_f % n_o
    a_f, b_f = A_o[seed_f, o_f], B_o[seed_f, o_f]
    run = jaw_runs(ent, geo, cfg)
    contact, cos_view, ok_pose = _frame_grasps(sp[seed_f], deltas[j_f], a_f, b_f, run, plane, cfg)
    noise = plane.noise_m if plane is not None else 0.0
    far, first, ok_jaws = classify_jaws(
        ent, run, surf.normals, surf.curvature, a_f, b_f, unit(sp[seed_f]), geo, cfg, noise
    )
    score = _score(far, first, run, cos_view, cfg)
    score = np.where(run.ok & ok_pose & ok_jaws & np.isfinite(score), np.clip(score, 0.0, 1.0), -1.0)
    fi = np.flatnonzero(score >= 0)  # one frame per (seed, orientation)
    if fi.size == 0:
        return None
    return Candidates(
        contacts_m=contact[fi],
        approaches=a_f[fi].copy(),
        baselines=b_f[fi].copy(),
        widths_m=run.width[fi],
        scores=score[fi],
    )


def _coarse_pass(
    sweep: NDArray[np.float64],
    labels: NDArray[np.int64],
    seeds: NDArray[np.int64],
    frames: Frames,
    geo: SweepGeometry,
    cfg: AntipodalConfig,
    plane: SupportPlane | None,
) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
    """``(so_f, j_f)``: the (seed, orientation) indices ``seed * O + o`` worth an exact sweep, and their depth indices.

    The slabs are swept on a ``coarse_sweep_voxel_m`` subsample (plus the seeds), the depths
    judged on an occupancy grid (:func:`~byogg.grasp.antipodal.sweep.coarse_best_depth`).
    """
    A_o, B_o, Y_o, o_ok = frames
    n_seeds, n_o = o_ok.shape
    sp = sweep[seeds]
    coarse = np.union1d(voxel_representatives(sweep, cfg.coarse_sweep_voxel_m), seeds)
    so, _, ex, _, ez = slab_entries(
        sweep[coarse],
        sp,
        A_o,
        B_o,
        Y_o,
        o_ok,
        geo,
        n_baselines=cfg.n_baseline_angles + 1,
        labels=labels[coarse],
        seed_labels=labels[seeds],
    )
    # per (seed, orientation): seed height above the table, axis components along its normal
    table = None
    if plane is not None:
        nrm = plane.normal
        table = (
            plane.signed_distance(sp).repeat(n_o),
            (A_o @ nrm).reshape(-1),
            np.abs(B_o @ nrm).reshape(-1),
            np.abs(Y_o @ nrm).reshape(-1),
        )
    deltas = np.asarray(cfg.depth_steps_m)
    best_j = coarse_best_depth(so, ex, ez, n_seeds * n_o, deltas, geo, cfg, table)  # -1 = none
    so_f = np.flatnonzero(best_j >= 0)
    return so_f, best_j[so_f]


def _exact_entries(
    sweep: NDArray[np.float64],
    labels: NDArray[np.int64],
    seeds: NDArray[np.int64],
    frames: Frames,
    so_f: NDArray[np.int64],
    j_f: NDArray[np.int64],
    geo: SweepGeometry,
    deltas: NDArray[np.float64],
) -> tuple[FrameEntries, NDArray[np.int64], NDArray[np.int64]] | None:
    """The entries of the frames ``so_f`` at their depths ``j_f`` on every sweep point; frames without any dropped.

    Returns:
        ``(entries, so_f, j_f)`` of the frames kept, or None when none is.
    """
    A_o, B_o, Y_o, _ = frames
    n_o = A_o.shape[1]
    n_f = so_f.size
    sf, of = so_f // n_o, so_f % n_o
    fr, pt, x, y, z = frame_entries(
        sweep,
        sweep[seeds],
        sf,
        A_o[sf, of],
        B_o[sf, of],
        Y_o[sf, of],
        deltas[j_f],
        geo,
        labels=labels,
        seed_labels=labels[seeds],
    )
    counts = np.bincount(fr, minlength=n_f)
    if not counts.all():  # (a frame always holds the seed; be safe anyway)
        kept = counts > 0
        fr = (np.cumsum(kept) - 1)[fr]
        so_f, j_f = so_f[kept], j_f[kept]
        n_f = so_f.size
        if n_f == 0:
            return None
    starts = np.searchsorted(fr, np.arange(n_f))
    return FrameEntries(frame=fr, point=pt, x=x, y=y, z=z, starts=starts, n=n_f), so_f, j_f


def _frame_grasps(
    seed_pts: NDArray[np.float64],
    depth_m: NDArray[np.float64],
    a_f: NDArray[np.float64],
    b_f: NDArray[np.float64],
    run: JawRuns,
    plane: SupportPlane | None,
    cfg: AntipodalConfig,
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.bool_]]:
    """``(contact (F, 3), cos_view (F,), ok (F,))`` of each frame's grasp.

    The contact is on the contact line (through the seed, ``depth_m`` along ``a``) at the first
    jaw's inner face; ``cos_view`` is the cosine between the approach and the viewing ray to the
    grasp centre, at least ``cos(max_approach_angle_rad)`` where ``ok``; with a plane, the boxes
    (and the hand envelope) must also clear it by ``table_inlier_m``.
    """
    g = cfg.gripper
    origin = seed_pts + depth_m[:, None] * a_f  # contact line through the seed, at depth delta
    contact = origin + (run.xc - 0.5 * run.width)[:, None] * b_f
    centre = origin + run.xc[:, None] * b_f - (g.base_to_contact_m - g.finger_base_z_m) * a_f
    cos_view = np.einsum("fi,fi->f", a_f, unit(centre))
    ok = cos_view >= math.cos(cfg.max_approach_angle_rad)
    if plane is not None:
        T = poses(contact, a_f, b_f, run.width, g.base_to_contact_m)
        ok &= boxes_clear_of_plane(T, run.width, g, plane, cfg.table_inlier_m, cfg.hand_envelope_m)
    return contact, cos_view, ok


def _score(far: Jaw, first: Jaw, run: JawRuns, cos_view: NDArray[np.float64], cfg: AntipodalConfig) -> NDArray:
    """(F,) :func:`~byogg.grasp.antipodal.score.antipodal_score` of each frame."""
    params = {
        "friction_half_angle_rad": cfg.friction_half_angle_rad,
        "max_contact_offset_m": cfg.max_contact_offset_m,
        "inferred_contact_weight": cfg.inferred_contact_weight,
    }
    q_far = contact_quality(far.angle, far.verified, far.reach, **params)
    q_first = contact_quality(first.angle, first.verified, first.reach, **params)
    q_depth, q_cover, q_count = hold_qualities(
        -run.zmin,
        far.cover,
        first.cover,
        run.n_run,
        depth_reference_m=cfg.depth_reference_m,
        count_reference=cfg.count_reference,
    )
    return antipodal_score(q_far, q_first, q_depth, q_cover, q_count, cos_view)
