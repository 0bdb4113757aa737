"""One trial's pupil value per eye, and the normalisation of every trial to its subject's baseline."""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray

from byogg.cogload.pupil.config import PupilConfig
from byogg.cogload.pupil.edge_trim import FixationTrims, fixation_trims
from byogg.cogload.pupil.results import (
    BaselineLevel,
    EyePupil,
    SkippedTrial,
    TrialPupil,
    TrialSpec,
    method_key,
)
from byogg.cogload.pupil.samples import usable_pupil_mask
from byogg.cogload.recording import GazeRecording

__all__ = ["LOSS_STEPS", "normalise_to_baseline", "trial_pupil"]

LOSS_STEPS = ("missing", "out_of_range", "not_fixation", "near_blink", "edge_trim")
"""The steps that take samples away, in the order they are applied (:func:`usable_pupil_mask`)."""


def _eye(
    masks: dict[str, NDArray[np.bool_]], sl: slice, p: NDArray[np.float64], cfg: PupilConfig
) -> EyePupil:
    used = masks["used"][sl]
    vals = p[sl][used]
    counts = {k: int(masks[k][sl].sum()) for k in LOSS_STEPS}
    reason = ""
    if len(vals) >= cfg.min_samples:
        mm = float(np.median(vals) if cfg.statistic == "median" else np.mean(vals))
    else:
        mm = float("nan")
        n = len(used)
        reason = "window" if n < cfg.min_samples else max(LOSS_STEPS, key=lambda k: counts[k])
    return EyePupil(mm=mm, n_used=int(used.sum()), no_value_reason=reason, **{f"n_{k}": v for k, v in counts.items()})


def _no_value_note(name: str, e: EyePupil, n: int, cfg: PupilConfig) -> str:
    """Why an eye has no value: its usable samples and every step that took samples, largest first."""
    if e.no_value_reason == "window":
        return f"{name} eye: the window has {n} samples (< {cfg.min_samples}), no value"
    lost = sorted(((getattr(e, f"n_{k}"), k) for k in LOSS_STEPS), reverse=True)
    what = ", ".join(f"{v} {k.replace('_', ' ')}" for v, k in lost if v)
    return (f"{name} eye: {e.n_used} usable samples of {n} (< {cfg.min_samples}), no value; "
            f"most lost to {e.no_value_reason.replace('_', ' ')} ({what})")


def _trim_report(trims: FixationTrims | None, i0: int, i1: int) -> dict[str, float | int]:
    """The trim the fixations that start in samples ``[i0, i1)`` got: count, mean per end (s), bounded."""
    if trims is None:
        return {}
    sel = (trims.runs[:, 0] >= i0) & (trims.runs[:, 0] < i1)
    k = int(sel.sum())
    if k == 0:
        return {"n_fixations": 0}
    return {
        "n_fixations": k,
        "edge_trim_start_s": float(trims.start_n[sel].mean() * trims.dt_s),
        "edge_trim_end_s": float(trims.end_n[sel].mean() * trims.dt_s),
        "n_fixations_trim_bounded": int(trims.bounded[sel].sum()),
    }


def trial_pupil(
    rec: GazeRecording,
    spec: TrialSpec,
    cfg: PupilConfig,
    *,
    fixation: NDArray[np.bool_] | None = None,
    fixation_source: str = "none",
    masks: tuple[dict[str, NDArray[np.bool_]], dict[str, NDArray[np.bool_]]] | None = None,
    trims: FixationTrims | None = None,
) -> TrialPupil | SkippedTrial:
    """Pupil diameter per eye over one trial window of ``rec``.

    Args:
        rec: the recording.
        spec: the trial (window in the recording's clock).
        cfg: selection parameters.
        fixation: (N,) bool fixation mask of the whole recording, or None (no filtering).
        fixation_source: where the mask came from (for the output).
        masks: precomputed :func:`usable_pupil_mask` results (left, right) for the whole recording.
        trims: the bounded fixation trims the masks were made with (reported per trial).

    Returns:
        A :class:`TrialPupil`, or a :class:`SkippedTrial` when the window has no samples.
    """
    t = rec.t_s
    if len(t) == 0:
        return SkippedTrial(spec=spec, reason="the recording has no gaze samples")
    t0, t1 = float(t[0]), float(t[-1])
    a = t0 if spec.start_s is None else float(spec.start_s)
    b = t1 if spec.stop_s is None else float(spec.stop_s)
    if not b > a:
        return SkippedTrial(spec=spec, reason=f"stop_s ({b:g}) is not after start_s ({a:g})")
    if b < t0 or a > t1:
        return SkippedTrial(
            spec=spec,
            reason=f"trial window [{a:.3f}, {b:.3f}] s is outside the recording ({t0:.3f}..{t1:.3f} s)",
        )
    notes: list[str] = []
    ca, cb = max(a, t0), min(b, t1)
    dt = rec.sample_interval_s if len(t) > 1 else 0.0
    if (ca - a) + (b - cb) > max(2.0 * dt, 0.01 * (b - a)):  # more than a rounding of the window's ends
        cover = (cb - ca) / (b - a)
        notes.append(
            f"window [{a:.3f}, {b:.3f}] s clipped to the recording ({t0:.3f}..{t1:.3f} s): "
            f"{100 * cover:.0f}% covered"
        )
    i0, i1 = int(np.searchsorted(t, ca, "left")), int(np.searchsorted(t, cb, "right"))
    sl = slice(i0, i1)
    n = i1 - i0
    if n == 0:
        return SkippedTrial(spec=spec, reason=f"no samples in the trial window [{ca:.3f}, {cb:.3f}] s")
    if masks is None:
        if fixation is not None and trims is None:
            v = cfg.fixation_edge_trim_s or 0.0
            trims = fixation_trims(t, fixation, (v, v), cfg)
        masks = (
            usable_pupil_mask(t, rec.pupil_left_mm, fixation, cfg, trims=trims),
            usable_pupil_mask(t, rec.pupil_right_mm, fixation, cfg, trims=trims),
        )
    left = _eye(masks[0], sl, rec.pupil_left_mm, cfg)
    right = _eye(masks[1], sl, rec.pupil_right_mm, cfg)
    for name, e in (("left", left), ("right", right)):
        if not np.isfinite(e.mm):
            notes.append(_no_value_note(name, e, n, cfg))
    frac = float(np.mean(fixation[sl])) if fixation is not None else float("nan")
    return TrialPupil(
        spec=spec,
        start_s=ca,
        stop_s=cb,
        n_samples=n,
        fixation_fraction=frac,
        fixation_source=fixation_source,
        left=left,
        right=right,
        notes=tuple(notes),
        **_trim_report(trims, i0, i1),
    )


def normalise_to_baseline(
    trials: Sequence[TrialPupil], baseline: str
) -> tuple[list[TrialPupil], dict[str, BaselineLevel], list[str]]:
    """Express every trial as % of its subject's baseline-method mean, per eye.

    Args:
        trials: analysed trials (any order, any subjects).
        baseline: baseline method name (compared with :func:`method_key`).

    Returns:
        (normalised trials in the same order, subject -> baseline level, messages).
    """
    key = method_key(baseline)
    by_subject: dict[str, list[TrialPupil]] = {}
    for tr in trials:
        by_subject.setdefault(tr.spec.subject, []).append(tr)
    levels: dict[str, BaselineLevel] = {}
    messages: list[str] = []
    for subj, ts in by_subject.items():
        base = [tr for tr in ts if method_key(tr.spec.method) == key]
        if not base:
            methods = sorted({tr.spec.method for tr in ts})
            messages.append(
                f"subject {subj}: no '{baseline}' trials (methods: {', '.join(methods)}); its % values "
                f"are left empty (mm values and statistics are still given)"
            )
            continue
        lv = {}
        for eye in ("left", "right"):
            vals = np.array([getattr(tr, eye).mm for tr in base], dtype=np.float64)
            ok = np.isfinite(vals)
            lv[eye] = float(vals[ok].mean()) if ok.any() else float("nan")
            if not ok.any():
                messages.append(
                    f"subject {subj}: no '{baseline}' trial has a {eye}-eye value; {eye} % left empty"
                )
        levels[subj] = BaselineLevel(left_mm=lv["left"], right_mm=lv["right"], n_trials=len(base))
    out = []
    for tr in trials:
        lv_ = levels.get(tr.spec.subject)
        if lv_ is None:
            out.append(tr)
            continue
        with np.errstate(invalid="ignore", divide="ignore"):
            pl = 100.0 * tr.left.mm / lv_.left_mm
            pr = 100.0 * tr.right.mm / lv_.right_mm
        out.append(dataclasses.replace(tr, pd_left_pct=float(pl), pd_right_pct=float(pr)))
    return out, levels, messages
