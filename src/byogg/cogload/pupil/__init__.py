"""Pupil diameter per trial on fixations, normalised to each subject's baseline method.

The recipe (paper, "Analysis on Cognitive Load"; ``docs/cognitive-load.md``):

1. Per recording, which samples are on fixations: the recording's own classification when it
   has one (Pro Lab "Eye movement type", a CSV flag), otherwise Tobii's I-VT filter on the
   gaze direction (:mod:`byogg.cogload.ivt`).
2. Per trial (a time window of a recording) and eye, the pupil diameter (mm) is the median
   (or mean) of the samples that have a plausible value (``pupil_min_mm``..``pupil_max_mm``),
   lie on a fixation and are more than ``blink_margin_s`` away from any missing pupil sample
   (the eyelid covers part of the pupil just before and after a blink, so the tracker reports
   too small a pupil there; the margin also covers tracking drop-outs), and are not in the first
   or last part of a fixation that saccade artefacts still reach (estimated from the data by
   :func:`estimate_edge_trim`, 0 on clean data; bounded per fixation by :func:`fixation_trims`
   so that every fixation keeps at least half of its samples and at least three).
3. Per subject and eye, the baseline is the mean of that eye's trial values over the
   subject's baseline-method trials (``real-hand``); every trial is expressed as
   ``100 * value / baseline`` percent.

Every sample that is not used is counted by reason, every trial that cannot be analysed is
kept as a :class:`SkippedTrial` with its reason: nothing is dropped silently.

Its parts: :mod:`~byogg.cogload.pupil.config` (:class:`PupilConfig`),
:mod:`~byogg.cogload.pupil.results` (the trial rows and results),
:mod:`~byogg.cogload.pupil.samples` (which samples count, step 1-2),
:mod:`~byogg.cogload.pupil.edge_trim` (the fixation edge trim),
:mod:`~byogg.cogload.pupil.trials` (one trial, step 2; the baselines, step 3) and
:mod:`~byogg.cogload.pupil.analysis` (:func:`analyze_pupil`, the whole study).
"""

from byogg.cogload.pupil.analysis import analyze_pupil
from byogg.cogload.pupil.config import FIXATION_SOURCES, STATISTICS, PupilConfig
from byogg.cogload.pupil.edge_trim import (
    FixationTrims,
    bounded_trim_samples,
    estimate_edge_trim,
    fixation_trims,
)
from byogg.cogload.pupil.results import (
    BaselineLevel,
    EdgeTrim,
    EyePupil,
    PupilAnalysis,
    SkippedTrial,
    TrialPupil,
    TrialSpec,
    method_key,
)
from byogg.cogload.pupil.samples import fixation_mask, usable_pupil_mask
from byogg.cogload.pupil.trials import normalise_to_baseline, trial_pupil

__all__ = [
    "FIXATION_SOURCES",
    "STATISTICS",
    "PupilConfig",
    "TrialSpec",
    "EyePupil",
    "TrialPupil",
    "SkippedTrial",
    "BaselineLevel",
    "PupilAnalysis",
    "method_key",
    "fixation_mask",
    "usable_pupil_mask",
    "EdgeTrim",
    "FixationTrims",
    "bounded_trim_samples",
    "estimate_edge_trim",
    "fixation_trims",
    "trial_pupil",
    "normalise_to_baseline",
    "analyze_pupil",
]
