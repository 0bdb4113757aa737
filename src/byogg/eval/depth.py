"""Monocular depth metrics (Eigen et al. 2014, the usual KITTI/NYU protocol).

Over the pixels whose ground truth lies in the valid band ``min_m < gt < max_m`` (0.2-2.0 m by
default, the paper's working range), with predictions clipped into the band:

* ``delta1``, ``delta2``, ``delta3``: fraction with ``max(gt / pred, pred / gt) < 1.25 ** k``;
* ``abs_rel``: mean ``|gt - pred| / gt``; ``sq_rel``: mean ``(gt - pred)^2 / gt``;
* ``rmse``: ``sqrt(mean((gt - pred)^2))`` metres; ``rmse_log``: the same on natural logs;
* ``log10``: mean ``|log10 gt - log10 pred|``;
* ``scale_ratio``: the median of ``gt / pred`` (> 1: the prediction is too near; 1.25 = 25 % too near).

Metrics are computed per image; the aggregate is their mean over images with at least one valid
pixel (as the standard evaluation scripts do), but for ``scale_ratio``, whose aggregate is the median over
the images (a ratio: the mean would weigh too-far and too-near images unequally).
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from dataclasses import dataclass

import numpy as np

from byogg.errors import ConfigError, ShapeError

__all__ = ["DepthBand", "METRICS", "MEDIAN_METRICS", "depth_metrics", "aggregate_metrics"]

METRICS = ("delta1", "delta2", "delta3", "abs_rel", "sq_rel", "rmse", "rmse_log", "log10", "scale_ratio")
MEDIAN_METRICS = ("scale_ratio",)


@dataclass(frozen=True)
class DepthBand:
    """The depth range evaluated, metres (exclusive at both ends, as the Eigen crop's ``gt > min & gt < max``)."""

    min_m: float = 0.2
    max_m: float = 2.0

    def __post_init__(self) -> None:
        if not (np.isfinite(self.min_m) and np.isfinite(self.max_m) and 0 < self.min_m < self.max_m):
            raise ConfigError(f"depth band: expected 0 < min < max, got {self.min_m}, {self.max_m}")


def depth_metrics(pred_m: np.ndarray, gt_m: np.ndarray, band: DepthBand | None = None) -> dict[str, float]:
    """The metrics of one image.

    Args:
        pred_m: (H, W) predicted depth, metres (0/NaN = no prediction: clipped to the band's minimum).
        gt_m: (H, W) ground-truth depth, metres (0 = no value).
        band: valid band of the ground truth (default 0.2-2.0 m).

    Returns:
        ``{metric: value}`` for :data:`METRICS` plus ``n_valid`` (pixels used); NaN metrics if none.

    Example:
        >>> m = depth_metrics(np.full((2, 2), 1.1), np.ones((2, 2)))
        >>> round(m["abs_rel"], 3), m["delta1"]
        (0.1, 1.0)
    """
    band = band or DepthBand()
    pred = np.asarray(pred_m, dtype=np.float64)
    gt = np.asarray(gt_m, dtype=np.float64)
    if pred.shape != gt.shape or pred.ndim != 2:
        raise ShapeError(
            f"depth metrics: expected two (H, W) maps of one size, got {pred.shape} and {gt.shape}",
            expected=gt.shape,
            actual=pred.shape,
        )
    valid = np.isfinite(gt) & (gt > band.min_m) & (gt < band.max_m)
    n = int(valid.sum())
    if n == 0:
        return {**{k: float("nan") for k in METRICS}, "n_valid": 0}
    g = gt[valid]
    p = np.nan_to_num(pred[valid], nan=0.0, posinf=band.max_m, neginf=0.0)
    p = np.clip(p, band.min_m, band.max_m)
    ratio = np.maximum(g / p, p / g)
    err = g - p
    return {
        "delta1": float(np.mean(ratio < 1.25)),
        "delta2": float(np.mean(ratio < 1.25**2)),
        "delta3": float(np.mean(ratio < 1.25**3)),
        "abs_rel": float(np.mean(np.abs(err) / g)),
        "sq_rel": float(np.mean(err**2 / g)),
        "rmse": float(np.sqrt(np.mean(err**2))),
        "rmse_log": float(np.sqrt(np.mean((np.log(g) - np.log(p)) ** 2))),
        "log10": float(np.mean(np.abs(np.log10(g) - np.log10(p)))),
        "scale_ratio": float(np.median(g / p)),
        "n_valid": n,
    }


def aggregate_metrics(rows: Iterable[Mapping[str, float]]) -> dict[str, float]:
    """Mean (median for :data:`MEDIAN_METRICS`) of each metric over the images with ``n_valid > 0``.

    Adds ``n_images`` and ``n_pixels``.
    """
    rows = [r for r in rows if r.get("n_valid", 0) > 0]
    out: dict[str, float] = {
        k: (float((np.median if k in MEDIAN_METRICS else np.mean)([r[k] for r in rows])) if rows else float("nan"))
        for k in METRICS
    }
    out["n_images"] = len(rows)
    out["n_pixels"] = int(sum(r["n_valid"] for r in rows))
    return out
