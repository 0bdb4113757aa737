"""Corners and KLT tracks of the ``anchored`` odometer (pixels ``(u, v) = (column, row)``).

The close range (the last centimetres of an approach: the target fills the image, its texture
is magnified, soft and low in contrast, the image moves by tens of pixels per frame under hand
tremor) decides the choices, each measured on rendered MuJoCo approaches
(:mod:`byogg.sim.sequences`):

* corners per image cell (``grid_cells``), each cell against its own strongest response: a
  soft close-up of the target next to a high-contrast background still gets corners, and the
  points stay spread over the image (a better conditioned PnP);
* ``klt_min_eig`` well below OpenCV's default (1e-4): at 2-4 cm most windows on a soft texture
  have a small gradient and were dropped by KLT's own eigenvalue test although they track well;
  the forward-backward check and RANSAC reject the ones that do not;
* corners must stand above the noise of their cell (``feature_noise_factor`` times the cell's median
  response): on a plain surface a camera's sensor noise gives isotropic corner responses everywhere,
  which KLT follows now and then by chance; they dilute the consensus of the real tracks and make
  most frames keyframes. Per cell, as the quality threshold, so that a soft texture keeps its corners
  (off by default);
* corners must be two-dimensional over the KLT window (``min_isotropy``): on a straight edge (a
  box's crease, a silhouette against a plain table, a stripe) KLT cannot see motion along the
  edge and slides along it, which pulls the pose as much as a true corner holds it. On plain
  scenes such edges are most of the strongest Shi-Tomasi responses (measured on MuJoCo approaches
  with plain tables and objects: of the F0 corners whose frame-1 track missed the true motion by
  over 1 px, 95 % had a window eigenvalue ratio under 0.05, against 2 % of the others).

The Python binding of OpenCV cannot pass pre-built pyramids to ``calcOpticalFlowPyrLK``
(opencv/opencv#4777), so the pyramids are rebuilt by each call; the cost is kept down by the
feature budget and the window size.
"""

from __future__ import annotations

import cv2
import numpy as np
from numpy.typing import NDArray

from byogg.geometry.camera import Intrinsics
from byogg.odometry.anchored.config import AnchoredConfig

__all__ = ["detect_corners", "isotropy", "mask_border", "track_klt"]

F64 = NDArray[np.float64]


def mask_border(mask: NDArray[np.uint8], border_px: int) -> None:
    """Clear a band of ``border_px`` pixels along the edges of ``mask`` (H, W), in place."""
    b = border_px
    if b:
        mask[:b] = 0
        mask[-b:] = 0
        mask[:, :b] = 0
        mask[:, -b:] = 0


def isotropy(gray: NDArray[np.uint8], window_px: int, v: NDArray[np.int64] | None = None, u: NDArray[np.int64] | None = None) -> NDArray[np.float32]:
    """Ratio of the smaller to the larger eigenvalue of the gradient structure tensor over a ``window_px``
    square: 0 on a straight edge or a flat region, 1 where the gradients point every way.

    Returns (H, W), or (M,) at pixels (rows ``v``, columns ``u``) when they are given (the box filters still
    run over the image; only the eigenvalues are computed at those pixels).
    """
    gx = cv2.Sobel(gray, cv2.CV_32F, 1, 0, ksize=3)
    gy = cv2.Sobel(gray, cv2.CV_32F, 0, 1, ksize=3)
    win = (window_px, window_px)
    a = cv2.boxFilter(cv2.multiply(gx, gx), -1, win)
    b = cv2.boxFilter(cv2.multiply(gy, gy), -1, win)
    c = cv2.boxFilter(cv2.multiply(gx, gy), -1, win)
    if v is not None and u is not None:
        a, b, c = a[v, u], b[v, u], c[v, u]
    half_tr = 0.5 * (a + b)
    disc = np.sqrt(np.maximum(0.25 * (a - b) ** 2 + c * c, 0.0))
    return (half_tr - disc) / np.maximum(half_tr + disc, 1e-12)


def detect_corners(
    gray: NDArray[np.uint8],
    mask: NDArray[np.uint8],
    n: int,
    cfg: AnchoredConfig,
    existing: NDArray[np.float32] | None = None,
) -> NDArray[np.float32]:
    """Up to ``n`` corners (M, 2) where ``mask`` is set, spread over a grid of cells.

    Corners are local maxima of the minimum-eigenvalue (Shi-Tomasi) response, at least
    ``min_feature_distance_px`` apart, above ``feature_noise_factor`` times the median response of their
    grid cell where ``mask`` is set (the noise floor of a plain surface), whose structure tensor over the KLT window is at least
    ``min_isotropy`` isotropic (:func:`isotropy`; no straight edges). Each cell gets the corners it lacks (its share of
    ``max_features`` minus the ``existing`` tracks (K, 2) in it), the strongest first, keeping those
    above ``feature_quality`` times the strongest response *of the cell*: a soft, low-contrast
    part of the image still gets corners next to a high-contrast one (a close-up of the target
    next to a textured background).

    Args:
        gray: (H, W) grey image.
        mask: (H, W) uint8, corners only where > 0.
        n: most corners to return.
        cfg: ``min_feature_distance_px``, ``feature_*``, ``grid_cells``, ``detect_downsample``,
            ``max_features``, ``min_isotropy``, ``window_px``.
        existing: (K, 2) current tracks, pixels (they count against their cell's share).
    """
    if n <= 0:
        return np.zeros((0, 2), np.float32)
    h, w = gray.shape
    f = cfg.detect_downsample
    if f > 1:
        small = cv2.resize(gray, (w // f, h // f), interpolation=cv2.INTER_AREA)
        small_mask = cv2.resize(mask, (w // f, h // f), interpolation=cv2.INTER_NEAREST)
    else:
        small, small_mask = gray, mask
    eig = cv2.cornerMinEigenVal(small, cfg.feature_block_px)
    half = max(1, int(round(cfg.min_feature_distance_px / (2 * f))))
    peak = cv2.dilate(eig, np.ones((2 * half + 1, 2 * half + 1), np.uint8))
    cand = (eig >= peak) & (small_mask > 0) & (eig > cfg.feature_min_eig)
    v, u = np.nonzero(cand)
    if u.size and cfg.feature_noise_factor > 0:
        keep = eig[v, u] > cfg.feature_noise_factor * _cell_medians(eig, small_mask, cfg.grid_cells)[
            (v * cfg.grid_cells[1] // eig.shape[0]) * cfg.grid_cells[0] + (u * cfg.grid_cells[0] // eig.shape[1])
        ]
        v, u = v[keep], u[keep]
    if u.size and cfg.min_isotropy > 0:
        # At half the detection resolution (a quarter of the cost): a window of half the side.
        half_img = cv2.pyrDown(small)
        win = max(3, int(round(cfg.window_px / (2 * f))) | 1)
        vh = np.minimum(v // 2, half_img.shape[0] - 1)
        uh = np.minimum(u // 2, half_img.shape[1] - 1)
        iso = isotropy(half_img, win, vh, uh) >= cfg.min_isotropy
        v, u = v[iso], u[iso]
    if u.size == 0:
        return np.zeros((0, 2), np.float32)
    score = eig[v, u]
    u = (u + 0.5) * f - 0.5
    v = (v + 0.5) * f - 0.5
    u = np.rint(u).astype(np.int64)
    v = np.rint(v).astype(np.int64)
    cols, rows = cfg.grid_cells
    cell = (v * rows // h) * cols + (u * cols // w)
    n_cells = cols * rows
    share = -(-cfg.max_features // n_cells)
    have = np.zeros(n_cells, np.int64)
    if existing is not None and len(existing):
        eu = np.clip(existing[:, 0].astype(np.int64), 0, w - 1)
        ev = np.clip(existing[:, 1].astype(np.int64), 0, h - 1)
        have = np.bincount((ev * rows // h) * cols + (eu * cols // w), minlength=n_cells)
    order = np.lexsort((-score, cell))  # by cell, strongest first
    cell, score, u, v = cell[order], score[order], u[order], v[order]
    first = np.searchsorted(cell, np.arange(n_cells))
    rank = np.arange(cell.size) - first[cell]
    cell_max = np.zeros(n_cells)
    np.maximum.at(cell_max, cell, score)
    strong = score >= cfg.feature_quality * cell_max[cell]
    first_round = strong & (rank < np.maximum(share - have, 0)[cell])
    # Each cell's share first (the strongest corners overall when they exceed n), then the budget
    # left by cells without enough corners goes to the strongest remaining ones.
    pick = np.flatnonzero(first_round)
    if pick.size > n:
        pick = pick[np.argsort(-score[pick], kind="stable")[:n]]
    elif pick.size < n:
        rest = np.flatnonzero(strong & ~first_round)
        rest = rest[np.argsort(-score[rest], kind="stable")[: n - pick.size]]
        pick = np.concatenate([pick, rest])
    return np.stack([u[pick], v[pick]], axis=1).astype(np.float32)


def _cell_medians(eig: NDArray[np.float32], mask: NDArray[np.uint8], cells: tuple[int, int]) -> F64:
    """(cols * rows,) median of ``eig`` (H, W) where ``mask`` is set in each grid cell (every 2nd pixel; 0
    where a cell has none), cells in row-major order as :func:`detect_corners` numbers them."""
    cols, rows = cells
    h, w = eig.shape
    out = np.zeros(cols * rows)
    for r in range(rows):
        for c in range(cols):
            sl = (slice(r * h // rows, (r + 1) * h // rows, 2), slice(c * w // cols, (c + 1) * w // cols, 2))
            vals = eig[sl][mask[sl] > 0]
            out[r * cols + c] = float(np.median(vals)) if vals.size else 0.0
    return out


def track_klt(
    prev: NDArray[np.uint8],
    cur: NDArray[np.uint8],
    p0: NDArray[np.float32],
    init: F64 | None,
    levels: int,
    K: Intrinsics,
    cfg: AnchoredConfig,
) -> tuple[NDArray[np.float32], NDArray[np.bool_]]:
    """KLT of ``p0`` (N, 2) from ``prev`` to ``cur`` (from ``init`` (N, 2) when given), checked backward.

    Args:
        prev: (H, W) grey image the points ``p0`` are in.
        cur: (H, W) grey image to track them into.
        p0: (N, 2) pixels in ``prev``.
        init: (N, 2) starting positions in ``cur`` (NaN rows start at ``p0``), or None.
        levels: pyramid levels above the full image.
        K: the camera (image size for the border test).
        cfg: KLT window, iterations, thresholds and ``border_px``.

    Returns:
        (N, 2) positions in ``cur`` and the (N,) mask of tracks that passed the status, border and
        forward-backward checks.
    """
    win = (cfg.window_px, cfg.window_px)
    crit = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, cfg.klt_iterations, cfg.klt_epsilon_px)
    p0 = np.ascontiguousarray(p0, dtype=np.float32).reshape(-1, 1, 2)
    kw = dict(winSize=win, maxLevel=levels, criteria=crit, minEigThreshold=cfg.klt_min_eig)
    if init is not None:
        guess = np.where(np.all(np.isfinite(init), axis=1, keepdims=True), init, p0.reshape(-1, 2))
        p1, st1, _ = cv2.calcOpticalFlowPyrLK(
            prev,
            cur,
            p0,
            guess.astype(np.float32).reshape(-1, 1, 2),
            flags=cv2.OPTFLOW_USE_INITIAL_FLOW,
            **kw,
        )
    else:
        p1, st1, _ = cv2.calcOpticalFlowPyrLK(prev, cur, p0, None, **kw)
    p1 = p1.reshape(-1, 2)
    b = cfg.border_px
    w, h = K.width_px, K.height_px
    good = (
        (st1.ravel() == 1) & (p1[:, 0] >= b) & (p1[:, 0] <= w - 1 - b) & (p1[:, 1] >= b) & (p1[:, 1] <= h - 1 - b)
    )
    # The backward pass only for the forward tracks that count (each point is tracked on its own: the
    # same result as checking all of them, at a fifth less KLT work on frames with camera effects).
    sel = np.flatnonzero(good)
    if sel.size:
        p0s = p0[sel]
        pb, st2, _ = cv2.calcOpticalFlowPyrLK(
            cur, prev, np.ascontiguousarray(p1[sel].reshape(-1, 1, 2)), p0s.copy(),
            flags=cv2.OPTFLOW_USE_INITIAL_FLOW, **kw,
        )
        fb = np.linalg.norm(pb.reshape(-1, 2) - p0s.reshape(-1, 2), axis=1)
        good[sel] = (st2.ravel() == 1) & (fb < cfg.fb_max_px)
    return p1, good
