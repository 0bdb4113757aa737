"""I-VT fixation filter on gaze directions (Tobii's I-VT, Olsen 2012).

Steps, in Olsen's order (A. Olsen, "The Tobii I-VT Fixation Filter: Algorithm description",
Tobii Technology, 2012), each with Tobii's default and each configurable:

1. Gap fill-in: per eye, linear interpolation of the gaze direction across runs of missing
   samples no longer than ``gap_fill_max_s`` (75 ms). Only the gaze is filled; pupil values
   are never interpolated.
2. Eye selection: ``average`` of the two eyes (Tobii's default; one eye when only one is
   valid), ``strict_average`` (both eyes required), ``left``, ``right`` or ``combined`` (the
   device's binocular direction, e.g. Glasses 3 ``gaze3d``).
3. Noise reduction: off by default (``none``), or a moving ``median`` / ``mean`` over
   ``noise_window_samples`` (3) samples.
4. Velocity: angle between the first and last sample of a window of ``velocity_window_s``
   (20 ms) centred on each sample, divided by the time between them, in deg/s. The window
   is at least the two neighbours of the sample. Angles are computed between 3-D unit
   vectors (``atan2(|a x b|, a . b)``), so no screen or scene geometry is needed.
5. Classification: fixation where velocity < ``velocity_threshold_degps`` (30 deg/s),
   saccade where >=, unclassified where the velocity cannot be computed (gaps, edges).
6. Merge adjacent fixations separated by at most ``merge_max_gap_s`` (75 ms) of other
   samples when the angle between their mean directions is at most ``merge_max_angle_deg``
   (0.5 deg); the samples between become fixation.
7. Discard fixations shorter than ``min_fixation_s`` (60 ms): they become unclassified.

Durations: a run of n samples lasts ``t_last - t_first + dt`` where ``dt`` is the nominal
sample interval (the median interval), so at 100 Hz 6 samples are 60 ms; a gap of n missing
samples lasts ``n dt``. Setting ``gap_fill_max_s``, ``merge_max_gap_s`` or ``min_fixation_s``
to 0 switches that step off.
"""

from __future__ import annotations

import logging
import warnings
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from byogg.errors import ShapeError
from byogg.registry import Registry
from byogg.validate import check_int, check_one_of, check_range, fail

__all__ = [
    "IVTConfig",
    "IVTResult",
    "UNCLASSIFIED",
    "FIXATION",
    "SACCADE",
    "EYE_SELECTIONS",
    "NOISE_REDUCTIONS",
    "classify_ivt",
    "angle_deg",
    "runs_of",
    "IVTFilter",
    "FIXATION_FILTER",
]

logger = logging.getLogger(__name__)

UNCLASSIFIED: int = 0
FIXATION: int = 1
SACCADE: int = 2

EYE_SELECTIONS = ("average", "strict_average", "left", "right", "combined")
NOISE_REDUCTIONS = ("none", "median", "mean")


@dataclass(frozen=True, slots=True, kw_only=True)
class IVTConfig:
    """Parameters of the I-VT filter (defaults: Tobii Pro Lab's "Tobii I-VT (Fixation)" preset).

    Attributes:
        gap_fill_max_s: longest run of missing gaze that is interpolated (Tobii: 75 ms; 0 = off).
        eye_selection: one of ``EYE_SELECTIONS`` (Tobii: average).
        noise_reduction: ``none`` (Pro Lab default), ``median`` or ``mean`` (moving window).
        noise_window_samples: odd window of the moving median / mean (Tobii: 3 samples).
        velocity_window_s: window of the velocity calculator (Tobii: 20 ms).
        velocity_threshold_degps: fixation below this angular velocity (Tobii: 30 deg/s).
        merge_max_gap_s: longest time between two fixations that may merge (Tobii: 75 ms; 0 = off).
        merge_max_angle_deg: largest angle between two fixations that may merge (Tobii: 0.5 deg).
        min_fixation_s: shorter fixations are discarded (Tobii: 60 ms; 0 = off).
    """

    gap_fill_max_s: float = 0.075
    eye_selection: str = "average"
    noise_reduction: str = "none"
    noise_window_samples: int = 3
    velocity_window_s: float = 0.020
    velocity_threshold_degps: float = 30.0
    merge_max_gap_s: float = 0.075
    merge_max_angle_deg: float = 0.5
    min_fixation_s: float = 0.060

    def __post_init__(self) -> None:
        for name in ("gap_fill_max_s", "merge_max_gap_s", "merge_max_angle_deg", "min_fixation_s"):
            check_range(f"IVTConfig.{name}", getattr(self, name), 0.0, 10.0)
        check_range("IVTConfig.velocity_window_s", self.velocity_window_s, 0.0, 1.0, lo_open=True, unit="s")
        check_range(
            "IVTConfig.velocity_threshold_degps", self.velocity_threshold_degps, 0.0, 2000.0, lo_open=True, unit="deg/s"
        )
        check_one_of("IVTConfig.eye_selection", self.eye_selection, EYE_SELECTIONS)
        check_one_of("IVTConfig.noise_reduction", self.noise_reduction, NOISE_REDUCTIONS)
        w = self.noise_window_samples
        check_int("IVTConfig.noise_window_samples", w, min_value=3, max_value=101)
        if w % 2 != 1:
            fail("IVTConfig.noise_window_samples", "an odd integer in [3, 101]", w)


@dataclass(frozen=True, slots=True, kw_only=True)
class IVTResult:
    """Output of :func:`classify_ivt`.

    Attributes:
        label: (N,) int8: ``UNCLASSIFIED`` (0), ``FIXATION`` (1) or ``SACCADE`` (2).
        velocity_degps: (N,) float64 angular velocity, deg/s, NaN where not computable.
        gaze_dir: (N, 3) float64 direction the velocity was computed on (after gap fill, eye
            selection and noise reduction), NaN rows where missing.
        fixations: (K, 2) int64 [start, stop) sample indices of the final fixations.
        sample_interval_s: nominal sample interval used for durations.
        n_gap_filled: samples whose gaze was interpolated (both eyes counted once per eye).
        n_merged: fixation pairs merged.
        n_discarded: fixations discarded as too short.
    """

    label: NDArray[np.int8]
    velocity_degps: NDArray[np.float64]
    gaze_dir: NDArray[np.float64]
    fixations: NDArray[np.int64]
    sample_interval_s: float
    n_gap_filled: int
    n_merged: int
    n_discarded: int

    @property
    def is_fixation(self) -> NDArray[np.bool_]:
        """(N,) bool: samples on a fixation."""
        return self.label == FIXATION


def angle_deg(a: NDArray[np.float64], b: NDArray[np.float64]) -> NDArray[np.float64]:
    """Angle between direction vectors, degrees (NaN where either is NaN).

    Args:
        a: (..., 3) directions (any length > 0).
        b: (..., 3) directions.

    Example:
        >>> float(angle_deg(np.array([0.0, 0.0, 1.0]), np.array([1.0, 0.0, 1.0])))
        45.0
    """
    cross = np.linalg.norm(np.cross(a, b), axis=-1)
    dot = np.sum(a * b, axis=-1)
    return np.degrees(np.arctan2(cross, dot))


def runs_of(mask: NDArray[np.bool_]) -> NDArray[np.int64]:
    """[start, stop) index pairs of the runs of True in ``mask``.

    Example:
        >>> runs_of(np.array([0, 1, 1, 0, 1], dtype=bool)).tolist()
        [[1, 3], [4, 5]]
    """
    m = np.concatenate([[False], np.asarray(mask, dtype=bool), [False]])
    d = np.diff(m.astype(np.int8))
    starts = np.flatnonzero(d == 1)
    stops = np.flatnonzero(d == -1)
    return np.stack([starts, stops], axis=1).astype(np.int64) if len(starts) else np.zeros((0, 2), dtype=np.int64)


def _normalise(v: NDArray[np.float64]) -> NDArray[np.float64]:
    n = np.linalg.norm(v, axis=-1, keepdims=True)
    with np.errstate(invalid="ignore", divide="ignore"):
        out = v / n
    out[~(n[..., 0] > 0)] = np.nan
    return out


def _valid_rows(d: NDArray[np.float64]) -> NDArray[np.bool_]:
    return np.isfinite(d).all(axis=1)


def _gap_fill(t: NDArray[np.float64], d: NDArray[np.float64], max_gap_s: float, dt: float) -> tuple[NDArray[np.float64], int]:
    """Interpolate runs of invalid rows bounded by valid rows when the run lasts <= max_gap_s."""
    d = d.copy()
    valid = _valid_rows(d)
    if max_gap_s <= 0 or valid.all() or not valid.any():
        return d, 0
    filled = 0
    for start, stop in runs_of(~valid):
        if start == 0 or stop == len(t):
            continue
        t0, t1 = t[start - 1], t[stop]
        if (t1 - t0) - dt > max_gap_s + 1e-9:
            continue
        w = ((t[start:stop] - t0) / (t1 - t0))[:, None]
        d[start:stop] = (1.0 - w) * d[start - 1] + w * d[stop]
        filled += stop - start
    return _normalise(d), filled


def _select_eye(left: NDArray[np.float64], right: NDArray[np.float64], combined: NDArray[np.float64] | None,
                how: str) -> NDArray[np.float64]:
    vl, vr = _valid_rows(left), _valid_rows(right)
    if how == "combined" or (not vl.any() and not vr.any()):
        if combined is None:
            return np.full_like(left, np.nan)
        return _normalise(np.asarray(combined, dtype=np.float64))
    if how == "left":
        return left.copy()
    if how == "right":
        return right.copy()
    out = np.full_like(left, np.nan)
    both = vl & vr
    out[both] = _normalise(left[both] + right[both])
    if how == "average":
        out[vl & ~vr] = left[vl & ~vr]
        out[vr & ~vl] = right[vr & ~vl]
    return out


def _smooth(d: NDArray[np.float64], how: str, window: int) -> NDArray[np.float64]:
    if how == "none" or len(d) < window:
        return d
    h = window // 2
    pad = np.pad(d, ((h, h), (0, 0)), constant_values=np.nan)
    win = np.lib.stride_tricks.sliding_window_view(pad, window, axis=0)  # (N, 3, window)
    with np.errstate(all="ignore"), warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # all-NaN windows
        out = np.nanmedian(win, axis=-1) if how == "median" else np.nanmean(win, axis=-1)
    out[~_valid_rows(d)] = np.nan
    return _normalise(out)


def _velocity(t: NDArray[np.float64], d: NDArray[np.float64], window_s: float, dt: float,
              max_span_s: float) -> NDArray[np.float64]:
    n = len(t)
    k = max(1, int(round(window_s / (2.0 * dt))))
    v = np.full(n, np.nan)
    if n <= 2 * k:
        return v
    a, b = d[: n - 2 * k], d[2 * k:]
    span = t[2 * k:] - t[: n - 2 * k]
    with np.errstate(invalid="ignore", divide="ignore"):
        vel = angle_deg(a, b) / span
    vel[span > max_span_s] = np.nan
    v[k: n - k] = vel
    return v


def _mean_dir(d: NDArray[np.float64]) -> NDArray[np.float64]:
    ok = _valid_rows(d)
    if not ok.any():
        return np.full(3, np.nan)
    return _normalise(d[ok].sum(axis=0)[None])[0]


def _merge_fixations(
    label: NDArray[np.int8], runs: list[list[int]], t: NDArray[np.float64], d: NDArray[np.float64], dt: float,
    cfg: IVTConfig,
) -> tuple[list[list[int]], int]:
    """Merge fixation runs ``[start, stop)`` separated by a short gap with a small angle; relabels the gaps."""
    n_merged = 0
    if cfg.merge_max_gap_s > 0 and len(runs) > 1:
        merged = [runs[0]]
        cur_dir = _mean_dir(d[runs[0][0]: runs[0][1]])
        for r in runs[1:]:
            prev = merged[-1]
            gap_s = t[r[0]] - t[prev[1] - 1] - dt
            nxt_dir = _mean_dir(d[r[0]: r[1]])
            ang = float(angle_deg(cur_dir, nxt_dir))
            if gap_s <= cfg.merge_max_gap_s + 1e-9 and np.isfinite(ang) and ang <= cfg.merge_max_angle_deg:
                label[prev[1]: r[0]] = FIXATION
                prev[1] = r[1]
                cur_dir = _mean_dir(d[prev[0]: prev[1]])
                n_merged += 1
            else:
                merged.append(r)
                cur_dir = nxt_dir
        runs = merged
    return runs, n_merged


def _discard_short(
    label: NDArray[np.int8], runs: list[list[int]], t: NDArray[np.float64], dt: float, cfg: IVTConfig
) -> tuple[list[tuple[int, int]], int]:
    """Drop fixation runs shorter than ``min_fixation_s`` (relabelled unclassified): (kept runs, count dropped)."""
    n_discarded = 0
    kept = []
    for s, e in runs:
        if cfg.min_fixation_s > 0 and (t[e - 1] - t[s] + dt) < cfg.min_fixation_s - 1e-9:
            label[s:e] = UNCLASSIFIED
            n_discarded += 1
        else:
            kept.append((s, e))
    return kept, n_discarded


def classify_ivt(
    t_s: NDArray[np.float64],
    gaze_dir_left: NDArray[np.float64],
    gaze_dir_right: NDArray[np.float64],
    cfg: IVTConfig | None = None,
    *,
    gaze_dir_combined: NDArray[np.float64] | None = None,
) -> IVTResult:
    """Classify every sample as fixation, saccade or unclassified with Tobii's I-VT filter.

    Args:
        t_s: (N,) float64 timestamps, seconds, strictly increasing.
        gaze_dir_left: (N, 3) float64 left-eye gaze directions (unit or not), NaN rows missing.
        gaze_dir_right: (N, 3) float64 right-eye gaze directions, NaN rows missing.
        cfg: filter parameters (default :class:`IVTConfig`).
        gaze_dir_combined: (N, 3) optional binocular direction, used for ``eye_selection="combined"``
            and when neither eye has a direction.

    Returns:
        The labels, velocities and fixations.

    Raises:
        ShapeError: inconsistent shapes.

    Example:
        >>> t = np.arange(40) * 0.01
        >>> yaw = np.where(t < 0.2, 0.0, 10.0)  # a 10 deg jump at 0.2 s
        >>> d = np.stack([np.sin(np.radians(yaw)), 0 * yaw, np.cos(np.radians(yaw))], 1)
        >>> r = classify_ivt(t, d, d)
        >>> r.fixations.tolist()
        [[1, 19], [21, 39]]
    """
    cfg = cfg or IVTConfig()
    t = np.asarray(t_s, dtype=np.float64)
    n = t.shape[0]
    left = np.asarray(gaze_dir_left, dtype=np.float64)
    right = np.asarray(gaze_dir_right, dtype=np.float64)
    for name, a in (("gaze_dir_left", left), ("gaze_dir_right", right)) + (
        (("gaze_dir_combined", np.asarray(gaze_dir_combined, dtype=np.float64)),) if gaze_dir_combined is not None else ()
    ):
        if a.shape != (n, 3):
            raise ShapeError(f"classify_ivt: {name} must be ({n}, 3), got {a.shape}", expected=(n, 3), actual=a.shape)
    if n < 2:
        return IVTResult(label=np.zeros(n, np.int8), velocity_degps=np.full(n, np.nan), gaze_dir=np.full((n, 3), np.nan),
                         fixations=np.zeros((0, 2), np.int64), sample_interval_s=float("nan"), n_gap_filled=0,
                         n_merged=0, n_discarded=0)
    dt = float(np.median(np.diff(t)))
    left, fl = _gap_fill(t, _normalise(left), cfg.gap_fill_max_s, dt)
    right, fr = _gap_fill(t, _normalise(right), cfg.gap_fill_max_s, dt)
    comb = None
    fc = 0
    if gaze_dir_combined is not None:
        comb, fc = _gap_fill(t, _normalise(np.asarray(gaze_dir_combined, dtype=np.float64)), cfg.gap_fill_max_s, dt)
    d = _select_eye(left, right, comb, cfg.eye_selection)
    d = _smooth(d, cfg.noise_reduction, cfg.noise_window_samples)
    k = max(1, int(round(cfg.velocity_window_s / (2.0 * dt))))
    max_span = 2 * k * dt * 1.5 + cfg.gap_fill_max_s
    vel = _velocity(t, d, cfg.velocity_window_s, dt, max_span)
    label = np.full(n, UNCLASSIFIED, dtype=np.int8)
    label[vel < cfg.velocity_threshold_degps] = FIXATION
    label[vel >= cfg.velocity_threshold_degps] = SACCADE

    # 6. merge adjacent fixations; 7. discard short fixations (both relabel ``label`` in place)
    runs, n_merged = _merge_fixations(label, [list(r) for r in runs_of(label == FIXATION)], t, d, dt, cfg)
    kept, n_discarded = _discard_short(label, runs, t, dt, cfg)
    fix = np.asarray(kept, dtype=np.int64).reshape(-1, 2)
    for a in (label, vel, d, fix):
        a.flags.writeable = False
    logger.debug("I-VT: %d samples, %d fixations, %d merged, %d discarded", n, len(fix), n_merged, n_discarded)
    return IVTResult(label=label, velocity_degps=vel, gaze_dir=d, fixations=fix, sample_interval_s=dt,
                     n_gap_filled=fl + fr + fc, n_merged=n_merged, n_discarded=n_discarded)


class IVTFilter:
    """:func:`classify_ivt` with a fixed configuration (the registered ``ivt`` fixation filter)."""

    def __init__(self, cfg: IVTConfig | None = None) -> None:
        self.cfg = cfg or IVTConfig()

    def classify(self, t_s: NDArray[np.float64], gaze_dir_left: NDArray[np.float64],
                 gaze_dir_right: NDArray[np.float64], gaze_dir_combined: NDArray[np.float64] | None = None) -> IVTResult:
        """See :func:`classify_ivt`."""
        return classify_ivt(t_s, gaze_dir_left, gaze_dir_right, self.cfg, gaze_dir_combined=gaze_dir_combined)


FIXATION_FILTER: Registry[IVTFilter] = Registry("fixation_filter")


@FIXATION_FILTER.register("ivt", config=IVTConfig, summary="Tobii I-VT fixation filter (Olsen 2012), Tobii's defaults")
def _make_ivt(cfg: IVTConfig) -> IVTFilter:
    return IVTFilter(cfg)
