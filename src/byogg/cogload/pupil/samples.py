"""Which samples of a recording count: fixations, plausible values, away from blinks and fixation edges."""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from byogg.cogload.ivt import classify_ivt
from byogg.cogload.pupil.config import PupilConfig
from byogg.cogload.pupil.edge_trim import FixationTrims, fixation_trims
from byogg.cogload.recording import GazeRecording

__all__ = ["fixation_mask", "usable_pupil_mask"]


def fixation_mask(
    rec: GazeRecording, cfg: PupilConfig
) -> tuple[NDArray[np.bool_] | None, str, dict[str, Any]]:
    """Which samples of ``rec`` are on fixations.

    Returns:
        (mask or None, source, info): ``mask`` is (N,) bool, or None with ``source == "none"``
        (no filtering asked for). ``source`` is ``recording``, ``ivt`` or ``none``; ``info`` holds
        I-VT counts. When fixations are asked for but cannot be had (no classification and no gaze
        direction), ``mask`` is None and ``source`` is ``"unavailable"``; ``info["reason"]`` says why.
    """
    how = cfg.fixations
    if how == "none":
        return None, "none", {}
    if how in ("auto", "recording") and rec.fixation is not None:
        return (
            np.asarray(rec.fixation, dtype=bool),
            "recording",
            {"n_fixation_samples": int(np.sum(rec.fixation))},
        )
    if how == "recording":
        return (
            None,
            "unavailable",
            {"reason": "the recording has no fixation classification (--fixations recording)"},
        )
    if not rec.has_gaze_direction:
        return (
            None,
            "unavailable",
            {
                "reason": "the recording has neither a fixation classification nor a gaze direction, so fixations "
                "cannot be detected (export Pro Lab's 'Eye movement type' or gaze direction columns, or "
                "pass --fixations none to use every sample)"
            },
        )
    res = classify_ivt(
        rec.t_s, rec.gaze_dir_left, rec.gaze_dir_right, cfg.ivt, gaze_dir_combined=rec.gaze_dir_combined
    )
    info = {
        "n_fixations": int(len(res.fixations)),
        "n_fixation_samples": int(np.sum(res.is_fixation)),
        "n_gap_filled": res.n_gap_filled,
        "n_merged": res.n_merged,
        "n_discarded_short": res.n_discarded,
    }
    return res.is_fixation, "ivt", info


def _near_invalid(
    t: NDArray[np.float64], invalid: NDArray[np.bool_], margin_s: float, dt: float
) -> NDArray[np.bool_]:
    """Samples within ``margin_s`` of an invalid sample or of a hole in the timestamps."""
    n = len(t)
    if margin_s <= 0 or n == 0:
        return np.zeros(n, dtype=bool)
    bad_t = [t[invalid]]
    if n > 1 and np.isfinite(dt):
        jumps = np.flatnonzero(np.diff(t) > 2.5 * dt)
        if len(jumps):  # virtual missing samples at both ends of each hole
            bad_t += [t[jumps] + dt, t[jumps + 1] - dt]
    bt = np.sort(np.concatenate(bad_t))
    if len(bt) == 0:
        return np.zeros(n, dtype=bool)
    j = np.searchsorted(bt, t)
    d_right = np.where(j < len(bt), bt[np.minimum(j, len(bt) - 1)] - t, np.inf)
    d_left = np.where(j > 0, t - bt[np.maximum(j - 1, 0)], np.inf)
    return (np.minimum(d_left, d_right) <= margin_s + 1e-9) & ~invalid


def usable_pupil_mask(
    t_s: NDArray[np.float64],
    pupil_mm: NDArray[np.float64],
    fixation: NDArray[np.bool_] | None,
    cfg: PupilConfig,
    *,
    edge_trim_s: tuple[float, float] | None = None,
    trims: FixationTrims | None = None,
) -> dict[str, NDArray[np.bool_]]:
    """Per-sample reasons for one eye over a whole recording.

    Args:
        t_s: (N,) seconds.
        pupil_mm: (N,) millimetres, NaN missing.
        fixation: (N,) bool or None (no fixation filtering).
        cfg: selection parameters.
        edge_trim_s: (start, end) wanted trim of every fixation, seconds, bounded per fixation by
            :func:`fixation_trims`; None = ``cfg.fixation_edge_trim_s`` at both ends (0 when that is
            None, i.e. still to be estimated).
        trims: the bounded trims of ``fixation`` already computed (then ``edge_trim_s`` is unused).

    Returns:
        Masks (N,) bool, mutually exclusive, keyed ``missing``, ``out_of_range``, ``not_fixation``,
        ``near_blink``, ``edge_trim`` and ``used``.
    """
    t = np.asarray(t_s, dtype=np.float64)
    p = np.asarray(pupil_mm, dtype=np.float64)
    n = len(t)
    dt = float(np.median(np.diff(t))) if n > 1 else float("nan")
    missing = ~np.isfinite(p) | (p <= 0)
    with np.errstate(invalid="ignore"):
        out = ~missing & ((p < cfg.pupil_min_mm) | (p > cfg.pupil_max_mm))
    invalid = missing | out
    rest = ~invalid
    if fixation is None:
        not_fix = np.zeros(n, dtype=bool)
    else:
        not_fix = rest & ~np.asarray(fixation, dtype=bool)
    rest &= ~not_fix
    near = _near_invalid(t, invalid, cfg.blink_margin_s, dt) & rest
    rest &= ~near
    if edge_trim_s is None:
        v = cfg.fixation_edge_trim_s or 0.0
        edge_trim_s = (v, v)
    trim = np.zeros(n, dtype=bool)
    if fixation is not None:
        if trims is None and (edge_trim_s[0] > 0 or edge_trim_s[1] > 0):
            trims = fixation_trims(t, fixation, edge_trim_s, cfg)
        if trims is not None:
            trim = trims.mask(n) & rest
    rest &= ~trim
    return {
        "missing": missing,
        "out_of_range": out,
        "not_fixation": not_fix,
        "near_blink": near,
        "edge_trim": trim,
        "used": rest,
    }
