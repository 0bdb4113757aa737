"""The paper's metric-scale operator psi for up-to-scale odometry (DPVO).

DPVO estimates poses up to an unknown scale. The paper (Methods, "Visual Odometry") makes
them metric with the median ratio between the metric depth D0 of the reference frame and
the VO depths of the patches whose source frame is F0:

    alpha* = median_k ( D0(u_k, v_k) / d_k^VO ) = median_k ( D0(u_k, v_k) * rho_k ),

with rho the VO inverse depth of each patch centre, and the metric translation
``t* = alpha* t_VO`` (rotations untouched).

The authors' code (``compute_scale_factor``, pooling branch) works at DPVO's 1/4 resolution:
D0 (480x640) is 4x4 average-pooled to D̄ (120x160), D̄ is read at the integer patch
centres (x, y) of the 1/4-resolution feature map, patches with 0.2 m <= D̄ <= 1.2 m are
kept, and the scale is the median of D̄ * rho. This module does the same, with these
decisions made explicit:

* Patch coordinates are **pooled-map coordinates**: ``(u, v) = (column, row)`` in the
  1/``pool`` resolution map, i.e. DPVO's 1/4-resolution patch centres when ``pool=4``. For
  full-resolution coordinates use ``pool=1`` (D̄ = D0). Fractional coordinates are rounded to
  the nearest cell; cells outside the pooled map make their patch invalid.
* Pooling drops the last ``H mod pool`` rows and ``W mod pool`` columns (like
  ``avg_pool2d`` with stride = kernel). Non-finite or non-positive D0 pixels mean "no depth"
  and are left out of the cell average; a cell without any depth is invalid (the authors'
  code assumes a dense D0, where this is the plain average).
* Patches with a non-finite or non-positive inverse depth (DPVO can produce those before it
  converges) are invalid.
* The band is inclusive on both ends and applies to D̄.
* The median is numpy's (mean of the two middle values for an even count); ``torch.median``
  in the authors' code returns the lower of the two. The difference is below the spread of
  the ratios.
* When fewer than ``min_patches`` patches are valid the result is ``NaN`` (not an
  exception): having no usable patch is an expected runtime situation (VO not initialised
  yet, target beyond the band), and the caller keeps selection disabled until a finite
  scale exists (as the authors' controller does). Bad inputs (shapes, pool, band) raise.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

from byogg.errors import ShapeError
from byogg.validate import check_int, check_pair

__all__ = ["pool_depth", "metric_scale_from_patches"]


def pool_depth(depth_m: ArrayLike, pool: int = 4) -> NDArray[np.float64]:
    """Average-pool a metric depth map by ``pool`` x ``pool`` cells, ignoring pixels without depth.

    Args:
        depth_m: (H, W) depth in metres; non-finite or <= 0 values mean "no depth".
        pool: cell side in pixels (>= 1).

    Returns:
        (H // pool, W // pool) float64 mean depth of each cell's valid pixels, metres;
        NaN for cells with no valid pixel.

    Raises:
        ShapeError: if ``depth_m`` is not 2-D or smaller than one cell.
        ConfigError: if ``pool`` < 1.

    Example:
        >>> pool_depth(np.array([[1.0, 3.0], [0.0, 2.0]]), pool=2)
        array([[2.]])
    """
    check_int("pool", pool, min_value=1)
    d = np.asarray(depth_m, dtype=np.float64)
    if d.ndim != 2 or d.shape[0] < pool or d.shape[1] < pool:
        raise ShapeError(
            f"depth_m: expected (H, W) with H, W >= pool={pool}, got {d.shape}",
            expected="(H, W)",
            actual=d.shape,
        )
    h, w = (d.shape[0] // pool) * pool, (d.shape[1] // pool) * pool
    d = d[:h, :w]
    valid = np.isfinite(d) & (d > 0)
    vals = np.where(valid, d, 0.0).reshape(h // pool, pool, w // pool, pool)
    cnt = valid.reshape(h // pool, pool, w // pool, pool).sum(axis=(1, 3))
    tot = vals.sum(axis=(1, 3))
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(cnt > 0, tot / np.maximum(cnt, 1), np.nan)


def metric_scale_from_patches(
    depth0_m: ArrayLike,
    patch_uv_px: ArrayLike,
    patch_inv_depth: ArrayLike,
    *,
    pool: int = 4,
    band_m: tuple[float, float] = (0.2, 1.2),
    min_patches: int = 1,
) -> float:
    """Metric scale of up-to-scale odometry from F0's patches: ``median(D̄ * rho)`` in the band.

    Args:
        depth0_m: (H, W) metric depth D0 of the reference frame F0, metres (full resolution).
        patch_uv_px: (K, 2) patch centres ``(u, v) = (column, row)`` in the **pooled** map
            (1/``pool`` resolution, DPVO's 1/4-resolution coordinates for ``pool=4``;
            full-resolution pixels when ``pool=1``).
        patch_inv_depth: (K,) the odometry's inverse depths of those patches (1 / VO units).
        pool: pooling factor of D0 (the authors: 4).
        band_m: ``(near, far)``: only patches with ``near <= D̄ <= far`` metres count.
        min_patches: fewest valid patches for a scale (>= 1).

    Returns:
        The scale ``alpha*`` (metres per VO unit): multiply VO translations by it. ``NaN``
        when fewer than ``min_patches`` patches are valid (see the module docstring).

    Raises:
        ShapeError: on inconsistent shapes.
        ConfigError: on a bad ``pool``, ``band_m`` or ``min_patches``.

    Example:
        >>> d = np.full((8, 8), 0.5)
        >>> metric_scale_from_patches(d, np.array([[0, 0], [1, 1]]), np.array([4.0, 4.0]), pool=4)
        2.0
    """
    check_pair("band_m", band_m, lo=0.0, strict=True, unit="metres")
    near, far = (float(x) for x in band_m)
    check_int("min_patches", min_patches, min_value=1)
    d_bar = pool_depth(depth0_m, pool)
    uv = np.asarray(patch_uv_px, dtype=np.float64)
    rho = np.asarray(patch_inv_depth, dtype=np.float64)
    if uv.ndim != 2 or uv.shape[1] != 2:
        raise ShapeError(f"patch_uv_px: expected (K, 2), got {uv.shape}", expected="(K, 2)", actual=uv.shape)
    if rho.shape != (uv.shape[0],):
        raise ShapeError(
            f"patch_inv_depth: expected ({uv.shape[0]},) to match patch_uv_px, got {rho.shape}",
            expected=(uv.shape[0],),
            actual=rho.shape,
        )
    hp, wp = d_bar.shape
    with np.errstate(invalid="ignore"):
        col = np.rint(uv[:, 0])
        row = np.rint(uv[:, 1])
    inside = np.isfinite(col) & np.isfinite(row) & (col >= 0) & (col < wp) & (row >= 0) & (row < hp)
    ci = np.where(inside, col, 0).astype(np.int64)
    ri = np.where(inside, row, 0).astype(np.int64)
    dk = np.where(inside, d_bar[ri, ci], np.nan)
    with np.errstate(invalid="ignore"):
        valid = inside & np.isfinite(dk) & (dk >= near) & (dk <= far) & np.isfinite(rho) & (rho > 0)
    if int(valid.sum()) < min_patches:
        return math.nan
    return float(np.median(dk[valid] * rho[valid]))
