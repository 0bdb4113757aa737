"""The whole pupil analysis of a study: fixations per recording, the edge trim, every trial, the baselines."""

from __future__ import annotations

import logging
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
from numpy.typing import NDArray

from byogg.cogload.pupil.config import PupilConfig
from byogg.cogload.pupil.edge_trim import FixationTrims, estimate_edge_trim, fixation_trims
from byogg.cogload.pupil.results import EdgeTrim, PupilAnalysis, SkippedTrial, TrialPupil, TrialSpec
from byogg.cogload.pupil.samples import fixation_mask, usable_pupil_mask
from byogg.cogload.pupil.trials import normalise_to_baseline, trial_pupil
from byogg.cogload.recording import GazeRecording

__all__ = ["analyze_pupil"]

logger = logging.getLogger(__name__)

_Fixations = tuple[NDArray[np.bool_] | None, str, dict[str, Any]]
_Masks = tuple[dict[str, NDArray[np.bool_]], dict[str, NDArray[np.bool_]], FixationTrims | None]


def analyze_pupil(
    specs: Sequence[TrialSpec],
    recordings: Mapping[str, GazeRecording],
    cfg: PupilConfig | None = None,
    *,
    baseline: str = "real-hand",
    load_errors: Mapping[str, str] | None = None,
) -> PupilAnalysis:
    """Per-trial, per-eye pupil diameter on fixations as % of each subject's baseline.

    Args:
        specs: trial table rows.
        recordings: recording key (``TrialSpec.recording``) -> loaded recording.
        cfg: selection parameters.
        baseline: the baseline method (default ``real-hand``).
        load_errors: recording key -> why it could not be loaded (its trials are skipped with it).

    Returns:
        The analysis; trials that could not be analysed are in ``skipped`` with their reason.
    """
    cfg = cfg or PupilConfig()
    load_errors = dict(load_errors or {})
    fixations, rec_info, messages = _fixations(specs, recordings, load_errors, cfg)
    trim = _edge_trim(fixations, recordings, cfg)
    if trim.note:
        messages.append(f"fixation edge trim {trim.note}")
    done, skipped = _trials(specs, recordings, load_errors, fixations, trim, cfg)
    normalised, levels, msgs = normalise_to_baseline(done, baseline)
    messages.extend(msgs)
    messages.extend(_bounded_trim_messages(done, trim))
    for sk in skipped:
        logger.info("trial %s/%s/%s skipped: %s", sk.spec.subject, sk.spec.method, sk.spec.trial, sk.reason)
    return PupilAnalysis(
        trials=tuple(normalised),
        skipped=tuple(skipped),
        baselines=levels,
        baseline_method=baseline,
        messages=tuple(messages),
        recordings=rec_info,
        edge_trim=trim,
    )


def _fixations(
    specs: Sequence[TrialSpec],
    recordings: Mapping[str, GazeRecording],
    load_errors: Mapping[str, str],
    cfg: PupilConfig,
) -> tuple[dict[str, _Fixations], dict[str, dict[str, Any]], list[str]]:
    """Pass 1: fixations of every recording some trial uses, a summary of each, and messages."""
    messages: list[str] = []
    rec_info: dict[str, dict[str, Any]] = {}
    fix_cache: dict[str, _Fixations] = {}
    for spec in specs:
        key = spec.recording
        if key in fix_cache or key in load_errors or key not in recordings:
            continue
        rec = recordings[key]
        mask, source, info = fixation_mask(rec, cfg)
        fix_cache[key] = (mask, source, info)
        rec_info[key] = {
            "format": rec.format,
            "n_samples": len(rec),
            "duration_s": rec.duration_s,
            "sample_interval_s": rec.sample_interval_s,
            "fixation_source": source,
            **info,
            **rec.report.as_dict(),
        }
        if rec.report.n_corrupt or rec.report.truncated:
            ex = f" (e.g. {rec.report.corrupt_examples[0]})" if rec.report.corrupt_examples else ""
            messages.append(
                f"{key}: {rec.report.n_corrupt} corrupt line(s) skipped{ex}"
                + ("; the file is truncated" if rec.report.truncated else "")
            )
        if source == "unavailable":
            messages.append(f"{key}: {info['reason']}")
    return fix_cache, rec_info, messages


def _edge_trim(
    fixations: Mapping[str, _Fixations], recordings: Mapping[str, GazeRecording], cfg: PupilConfig
) -> EdgeTrim:
    """Pass 2: the fixation edge trim, fixed by the config or estimated over every fixation of the study (both eyes)."""
    usable = {k: v for k, v in fixations.items() if v[1] not in ("unavailable", "none")}
    if cfg.fixation_edge_trim_s is None and usable:
        items = []
        for key, (mask, _, _) in usable.items():
            rec = recordings[key]
            for p in (rec.pupil_left_mm, rec.pupil_right_mm):
                m = usable_pupil_mask(rec.t_s, p, mask, cfg, edge_trim_s=(0.0, 0.0))
                items.append((rec.t_s, p, mask, m["used"]))
        return estimate_edge_trim(items, cfg)
    v = cfg.fixation_edge_trim_s or 0.0
    return EdgeTrim(start_s=v, end_s=v, estimated=False)


def _trials(
    specs: Sequence[TrialSpec],
    recordings: Mapping[str, GazeRecording],
    load_errors: Mapping[str, str],
    fixations: Mapping[str, _Fixations],
    trim: EdgeTrim,
    cfg: PupilConfig,
) -> tuple[list[TrialPupil], list[SkippedTrial]]:
    """Pass 3: every trial, in table order: (analysed, skipped with the reason)."""
    done: list[TrialPupil] = []
    skipped: list[SkippedTrial] = []
    masks_cache: dict[str, _Masks] = {}
    for spec in specs:
        key = spec.recording
        if key in load_errors:
            skipped.append(SkippedTrial(spec=spec, reason=f"recording not loaded: {load_errors[key]}"))
            continue
        rec = recordings.get(key)
        if rec is None:
            skipped.append(SkippedTrial(spec=spec, reason=f"recording {key!r} not found"))
            continue
        mask, source, info = fixations[key]
        if source == "unavailable":
            skipped.append(SkippedTrial(spec=spec, reason=f"no fixations: {info['reason']}"))
            continue
        if key not in masks_cache:
            tr = fixation_trims(rec.t_s, mask, (trim.start_s, trim.end_s), cfg) if mask is not None else None
            masks_cache[key] = (
                usable_pupil_mask(rec.t_s, rec.pupil_left_mm, mask, cfg, trims=tr),
                usable_pupil_mask(rec.t_s, rec.pupil_right_mm, mask, cfg, trims=tr),
                tr,
            )
        ml, mr, tr = masks_cache[key]
        res = trial_pupil(rec, spec, cfg, fixation=mask, fixation_source=source, masks=(ml, mr), trims=tr)
        if isinstance(res, SkippedTrial):
            skipped.append(res)
        else:
            done.append(res)
    return done, skipped


def _bounded_trim_messages(trials: Sequence[TrialPupil], trim: EdgeTrim) -> list[str]:
    """A message per method most of whose fixations got less trim than wanted (they are shorter than it).

    With an estimated trim it adds the estimate's profile at the offset these fixations were trimmed
    to: how far off the pupil still is in the samples they keep first.
    """
    by: dict[str, list[TrialPupil]] = {}
    for t in trials:
        by.setdefault(t.spec.method, []).append(t)
    out = []
    for m, ts in by.items():
        n = sum(t.n_fixations for t in ts)
        nb = sum(t.n_fixations_trim_bounded for t in ts)
        if n == 0 or 2 * nb <= n:
            continue
        got = (sum(t.edge_trim_start_s * t.n_fixations for t in ts) / n,
               sum(t.edge_trim_end_s * t.n_fixations for t in ts) / n)
        msg = (f"{m}: {nb} of {n} fixations are shorter than the edge trim allows; they got "
               f"{1e3 * got[0]:.0f}/{1e3 * got[1]:.0f} ms after onsets/before offsets on average "
               f"({1e3 * trim.start_s:.0f}/{1e3 * trim.end_s:.0f} ms wanted)")
        dev = []
        if np.isfinite(trim.dt_s) and trim.dt_s > 0:
            for prof, g, want in ((trim.profile_start_pct, got[0], trim.start_s),
                                  (trim.profile_end_pct, got[1], trim.end_s)):
                k = int(round(g / trim.dt_s))
                if want > g + 1e-9 and k < len(prof) and np.isfinite(prof[k]):
                    dev.append(prof[k])
        if dev:
            msg += f"; the estimate's profile has the pupil {max(dev, key=abs):+.1f}% off at that offset"
        out.append(msg)
    return out
