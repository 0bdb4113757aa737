"""The contacts of the jaws: verified, inferred or neither, and the rules a grasp's two contacts obey.

A contact (the points of the squeezed run within ``near_contact_m`` of the jaw's extreme along
``b``) is *verified* (1) by its normals: their mean (less its component along ``a`` at a band,
as PCA normals are biased toward the camera at silhouettes) lies in the jaw's friction cone of
half-angle ``atan(friction_coef)`` (+b at the far jaw, -b at the first one), unless the points'
curvature says they lie on an edge, whose mean normal is the bisector of its faces; or (2) as a
*band*: the points within ``contact_band_width_m`` of the extreme run along ``a`` for at least
``contact_band_min_depth_m`` (and 5x the depth noise) and their plane does not tilt across the
pad (the surface is tangent to the approach there: a smooth silhouette, a side face seen nearly
edge-on). Otherwise it may be *inferred*: the edge of a flat face that the gripper approaches
head-on and the camera sees well, whose hidden side face is assumed to continue along ``a`` (a
box seen from one side). At each jaw the silhouette of the squeezed points across the pad must
lie in the cone: no tilt, no vertex (a box squeezed along its diagonal).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from byogg.grasp.antipodal.config import AntipodalConfig
from byogg.grasp.antipodal.stats import (
    cone_angle,
    contact_stats,
    depth_extent,
    mean_of,
    normal_agreement,
    partial_tilt,
    silhouette_angle,
)
from byogg.grasp.antipodal.sweep import FrameEntries, JawRuns, SweepGeometry

__all__ = ["Jaw", "classify_jaws", "jaw_rules"]


@dataclass(frozen=True, slots=True)
class Jaw:
    """One jaw's contact in each frame, (F,) arrays: the far jaw (at ``+b``) or the first one.

    Attributes:
        angle: angle (rad) of the contact to the jaw's closing axis: of its mean normal or its
            band's tilt, and at least its silhouette's (inf: unknown).
        verified: the contact is verified (by its normals or as a band).
        inferred: it is inferred (not verified; the edge of a flat face approached head-on).
        reach: deepest ``z`` of its points relative to the contact line (-inf without points).
        top: shallowest ``z`` of its points (inf without points).
        cover: fraction of the pad's bins that its silhouette occupies.
        silhouette_ok: its silhouette across the pad lies in the friction cone.
    """

    angle: NDArray[np.float64]
    verified: NDArray[np.bool_]
    inferred: NDArray[np.bool_]
    reach: NDArray[np.float64]
    top: NDArray[np.float64]
    cover: NDArray[np.float64]
    silhouette_ok: NDArray[np.bool_]


def classify_jaws(
    ent: FrameEntries,
    run: JawRuns,
    normals: NDArray[np.float64],
    curvature: NDArray[np.float64],
    a_f: NDArray[np.float64],
    b_f: NDArray[np.float64],
    ray_f: NDArray[np.float64],
    geo: SweepGeometry,
    cfg: AntipodalConfig,
    noise_m: float,
) -> tuple[Jaw, Jaw, NDArray[np.bool_]]:
    """``(far jaw, first jaw, ok (F,))``: the two contacts of every frame and whether they make a grasp.

    Args:
        ent: the frames' entries.
        run: the squeezed run of each frame.
        normals, curvature: (P, 3), (P,) of the sweep points.
        a_f, b_f, ray_f: (F, 3) approach, baseline and viewing ray (to the seed) of each frame.
        geo: sweep geometry.
        cfg: the configuration.
        noise_m: depth noise (the support plane's), 0 without one.
    """
    args = (ent, run, normals, curvature, a_f, b_f, ray_f, geo, cfg, noise_m)
    far, first = _jaw(True, *args), _jaw(False, *args)
    return far, first, jaw_rules(far, first, cfg)


def jaw_rules(far: Jaw, first: Jaw, cfg: AntipodalConfig) -> NDArray[np.bool_]:
    """(F,) whether the two contacts make a grasp.

    Both silhouettes lie in the cone; each contact is verified or inferred; the hidden face of an
    inferred contact reaches the contact line, so the object must be seen to extend that far
    along ``a`` at the verified one; at least one is verified (``require_verified_contact``),
    both if inferred contacts weigh nothing; a verified contact's points reach within
    ``max_contact_offset_m`` of the contact line (where the fingers are).
    """
    tol = cfg.near_contact_m + cfg.max_contact_offset_m / 2
    ok = far.silhouette_ok & first.silhouette_ok
    ok &= (far.verified | far.inferred) & (first.verified | first.inferred)
    ok &= ~first.inferred | (-first.reach <= np.where(far.verified, far.reach - far.top, -np.inf) + tol)
    ok &= ~far.inferred | (-far.reach <= np.where(first.verified, first.reach - first.top, -np.inf) + tol)
    if cfg.require_verified_contact:  # (the two rules above already reject two inferred contacts)
        ok &= far.verified | first.verified
    if cfg.inferred_contact_weight <= 0:
        ok &= far.verified & first.verified
    ok &= ~far.verified | (far.reach >= -cfg.max_contact_offset_m)
    ok &= ~first.verified | (first.reach >= -cfg.max_contact_offset_m)
    return ok


def _jaw(
    far: bool,
    ent: FrameEntries,
    run: JawRuns,
    normals: NDArray[np.float64],
    curvature: NDArray[np.float64],
    a_f: NDArray[np.float64],
    b_f: NDArray[np.float64],
    ray_f: NDArray[np.float64],
    geo: SweepGeometry,
    cfg: AntipodalConfig,
    noise_m: float,
) -> Jaw:
    """The contact of the far jaw (``far``: at the run's ``xmax``, closing along ``-b``) or the first one."""
    fr, pt, x, n_f = ent.frame, ent.point, ent.x, ent.n
    in_run = run.in_run
    if far:
        edge = run.xmax[fr]
        near = in_run & (x >= edge - cfg.near_contact_m)
        wide = in_run & (x >= edge - cfg.contact_band_width_m)
        inner = in_run & (x <= edge - 0.01) & (x >= edge - 0.02)
        axis = b_f
    else:
        edge = run.xmin[fr]
        near = in_run & (x <= edge + cfg.near_contact_m)
        wide = in_run & (x <= edge + cfg.contact_band_width_m)
        inner = in_run & (x >= edge + 0.01) & (x <= edge + 0.02)
        axis = -b_f
    alpha = cfg.friction_half_angle_rad
    _, face, view, reach, top = contact_stats(normals, b_f, a_f, ray_f, pt, fr, ent.z, near, n_f)
    # a band is longer than the depth noise (noise spreads points along the rays)
    band_min = max(cfg.contact_band_min_depth_m, cfg.contact_band_noise_factor * noise_m)
    band = depth_extent(ent.z, wide, ent.starts) >= band_min
    ang = cone_angle(normals, pt, fr, near, n_f, axis, a_f, band)
    ang[mean_of(curvature, pt, fr, near, n_f) > cfg.max_contact_curvature] = np.inf
    tilt = np.where(band, partial_tilt(x, ent.y, ent.z, fr, wide, n_f), np.inf)
    ang = np.minimum(ang, tilt)
    verified = ang <= alpha
    th, cover = _silhouette(far, ent, run, geo, cfg, noise_m)
    # inferred: the face must be flat up to the edge (its normals at the edge and 1-2 cm inside
    # agree: a sphere's cap does not), approached head-on and seen well (not the grazing
    # visibility boundary of a rounded object)
    flat = normal_agreement(normals, pt, fr, near, inner, n_f) >= math.cos(cfg.inferred_flatness_max_angle_rad)
    inferred = (
        ~verified
        & (face >= math.cos(cfg.inferred_face_max_angle_rad))
        & (view >= math.cos(cfg.inferred_view_max_angle_rad))
        & flat
    )
    return Jaw(
        angle=np.maximum(ang, th),
        verified=verified,
        inferred=inferred,
        reach=reach,
        top=top,
        cover=cover,
        silhouette_ok=th <= alpha,
    )


def _silhouette(
    far: bool, ent: FrameEntries, run: JawRuns, geo: SweepGeometry, cfg: AntipodalConfig, noise_m: float
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """``(angle (F,), cover (F,))`` of the jaw's silhouette: the run's extreme toward it in each of ``contour_bins``.

    The angle counts beyond what the sampling and the noise explain (sparse bins and noise lower
    a bin's extreme); see :func:`~byogg.grasp.antipodal.stats.silhouette_angle`.
    """
    n_f, nyb = ent.n, cfg.contour_bins
    yb = np.clip(np.floor((ent.y + geo.half_f) / (2 * geo.half_f / nyb)).astype(np.int64), 0, nyb - 1)
    key = ent.frame[run.in_run] * nyb + yb[run.in_run]
    x = ent.x[run.in_run]
    yc = (np.arange(nyb) + 0.5) * (2 * geo.half_f / nyb) - geo.half_f
    peak_tol = 0.5 * cfg.voxel_m + 1.5 * noise_m
    if far:
        cmax = np.full(n_f * nyb, -np.inf)
        np.maximum.at(cmax, key, x)
        return silhouette_angle(cmax.reshape(n_f, nyb), yc, peak_tol)
    cmin = np.full(n_f * nyb, np.inf)
    np.minimum.at(cmin, key, x)
    return silhouette_angle(-cmin.reshape(n_f, nyb), yc, peak_tol)
