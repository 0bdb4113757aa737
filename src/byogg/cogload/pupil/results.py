"""What the pupil analysis takes and gives: trial table rows, per-trial values, baselines, the whole analysis."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

__all__ = [
    "BaselineLevel",
    "EdgeTrim",
    "EyePupil",
    "PupilAnalysis",
    "SkippedTrial",
    "TrialPupil",
    "TrialSpec",
    "method_key",
]


def method_key(name: str) -> str:
    """Case- and separator-insensitive key of a method name ("Real-Hand" == "real_hand" == "real hand").

    Example:
        >>> method_key("Real_Hand") == method_key("real-hand")
        True
    """
    return "-".join(str(name).strip().lower().replace("_", " ").replace("-", " ").split())


@dataclass(frozen=True, slots=True, kw_only=True)
class TrialSpec:
    """One row of a trial table.

    Attributes:
        subject: subject id.
        method: control method (``real-hand`` for the baseline).
        trial: trial id (as written in the table).
        recording: key of the recording in the mapping given to :func:`analyze_pupil`
            (normally the resolved path).
        start_s: window start in the recording's clock, seconds (None = recording start).
        stop_s: window end, seconds (None = recording end).
        extra: other columns of the row worth keeping (object, outcome, ...).
        origin: where the row came from, for messages (``"trials.csv:7"``).
    """

    subject: str
    method: str
    trial: str
    recording: str
    start_s: float | None = None
    stop_s: float | None = None
    extra: dict[str, str] = field(default_factory=dict)
    origin: str = ""


@dataclass(frozen=True, slots=True, kw_only=True)
class EyePupil:
    """Pupil value of one eye in one trial and how the window's samples were used.

    Every sample of the window falls in exactly one count, in this order: ``n_missing``,
    ``n_out_of_range``, ``n_not_fixation``, ``n_near_blink``, ``n_edge_trim``, ``n_used``.

    Attributes:
        mm: the trial's pupil diameter, millimetres (NaN: fewer than ``min_samples`` usable).
        n_used: samples the value was computed from.
        n_missing: samples without a pupil value (blinks, lost tracking, eye missing).
        n_out_of_range: values outside the plausible range.
        n_not_fixation: plausible values not on a fixation.
        n_near_blink: fixation values within ``blink_margin_s`` of a missing value.
        n_edge_trim: fixation values dropped by the fixation edge trim.
        no_value_reason: without a value, the step that took most of the window's samples
            (``missing``, ``out_of_range``, ``not_fixation``, ``near_blink``, ``edge_trim``; ``window``
            when the window itself has fewer samples than needed); empty with a value.
    """

    mm: float
    n_used: int = 0
    n_missing: int = 0
    n_out_of_range: int = 0
    n_not_fixation: int = 0
    n_near_blink: int = 0
    n_edge_trim: int = 0
    no_value_reason: str = ""


@dataclass(frozen=True, slots=True, kw_only=True)
class TrialPupil:
    """Result of one trial.

    Attributes:
        spec: the trial table row.
        start_s: window start actually used (clipped to the recording), seconds.
        stop_s: window end actually used, seconds.
        n_samples: samples in the window.
        fixation_fraction: fraction of the window's samples on fixations (NaN with ``fixations=none``).
        fixation_source: ``recording``, ``ivt`` or ``none``.
        left: left-eye value and counts.
        right: right-eye value and counts.
        pd_left_pct: left value as % of the subject's left baseline (NaN until normalised / no baseline).
        pd_right_pct: right value as % of the subject's right baseline.
        notes: warnings about this trial.
        n_fixations: fixations that start in the window (0 without fixation filtering).
        edge_trim_start_s: mean trim these fixations got after their onsets, seconds.
        edge_trim_end_s: mean trim they got before their offsets, seconds.
        n_fixations_trim_bounded: fixations whose trim their length bounded.
    """

    spec: TrialSpec
    start_s: float
    stop_s: float
    n_samples: int
    fixation_fraction: float
    fixation_source: str
    left: EyePupil
    right: EyePupil
    pd_left_pct: float = float("nan")
    pd_right_pct: float = float("nan")
    notes: tuple[str, ...] = ()
    n_fixations: int = 0
    edge_trim_start_s: float = 0.0
    edge_trim_end_s: float = 0.0
    n_fixations_trim_bounded: int = 0

    @property
    def status(self) -> str:
        """``ok`` (both eyes), ``partial`` (one eye, or notes) or ``no_value``."""
        nl, nr = np.isfinite(self.left.mm), np.isfinite(self.right.mm)
        if not nl and not nr:
            return "no_value"
        return "ok" if nl and nr and not self.notes else "partial"


@dataclass(frozen=True, slots=True, kw_only=True)
class SkippedTrial:
    """A trial table row that could not be analysed, and why."""

    spec: TrialSpec
    reason: str


@dataclass(frozen=True, slots=True, kw_only=True)
class BaselineLevel:
    """A subject's baseline pupil diameter per eye (mean of its baseline trials), millimetres."""

    left_mm: float
    right_mm: float
    n_trials: int


@dataclass(frozen=True, slots=True, kw_only=True)
class EdgeTrim:
    """How much of each fixation's start and end the analysis wants to drop, and the evidence for it.

    The trim each fixation actually gets is bounded by its length (``PupilConfig.max_edge_trim_frac``,
    ``min_fixation_samples_kept``); :class:`TrialPupil` reports what each trial's fixations got.

    Attributes:
        start_s: wanted trim after each fixation onset, seconds.
        end_s: wanted trim before each fixation offset, seconds.
        estimated: whether it was estimated from the data (else fixed by the config).
        profile_start_pct: median deviation (%) of the pupil from its own fixation's middle at
            sample 0, 1, 2, ... after the onsets of the fixations long enough to take part.
        profile_end_pct: the same at sample 0, 1, 2, ... before the offsets.
        n_profiles: fixation-eye pairs the profiles rest on.
        n_fixations: fixation-eye pairs in the study.
        min_fixation_s: the shortest fixation that could take part in the estimate, seconds.
        dt_s: the sample interval of the profiles' offsets, seconds.
        note: why it was not estimated, or that it reached the longest trim considered.
    """

    start_s: float
    end_s: float
    estimated: bool
    profile_start_pct: tuple[float, ...] = ()
    profile_end_pct: tuple[float, ...] = ()
    n_profiles: int = 0
    n_fixations: int = 0
    min_fixation_s: float = float("nan")
    dt_s: float = float("nan")
    note: str = ""


@dataclass(frozen=True, slots=True, kw_only=True)
class PupilAnalysis:
    """Everything :func:`analyze_pupil` computed.

    Attributes:
        trials: analysed trials, in table order, normalised.
        skipped: rows that could not be analysed, with reasons.
        baselines: subject -> baseline level (only subjects that have baseline trials).
        baseline_method: the baseline method's name as given.
        messages: warnings about the whole analysis (missing baselines, recordings, ...).
        recordings: recording key -> a summary (reader counts, fixation source, I-VT counts).
        edge_trim: the fixation edge trim used (estimated or fixed).
    """

    trials: tuple[TrialPupil, ...]
    skipped: tuple[SkippedTrial, ...]
    baselines: dict[str, BaselineLevel]
    baseline_method: str
    messages: tuple[str, ...]
    recordings: dict[str, dict[str, Any]]
    edge_trim: EdgeTrim | None = None

    def counts(self) -> dict[str, int]:
        """Totals of trials and samples by what happened to them."""
        c: dict[str, int] = {
            "trials_in_table": len(self.trials) + len(self.skipped),
            "trials_analysed": len(self.trials),
            "trials_skipped": len(self.skipped),
            "trials_without_value": sum(t.status == "no_value" for t in self.trials),
            "trials_without_baseline": sum(t.spec.subject not in self.baselines for t in self.trials),
        }
        for eye in ("left", "right"):
            for k in (
                "n_used",
                "n_missing",
                "n_out_of_range",
                "n_not_fixation",
                "n_near_blink",
                "n_edge_trim",
            ):
                c[f"samples_{k[2:]}_{eye}"] = int(sum(getattr(getattr(t, eye), k) for t in self.trials))
        c["recording_lines_corrupt"] = int(sum(r.get("n_corrupt", 0) for r in self.recordings.values()))
        c["recording_samples_empty"] = int(sum(r.get("n_empty", 0) for r in self.recordings.values()))
        return c
