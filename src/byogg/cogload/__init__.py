"""Cognitive load from pupil diameter (the paper's "Analysis on Cognitive Load", Fig. 5).

Pure analysis, no file I/O (readers are in :mod:`byogg.io.tobii` and :mod:`byogg.io.pupil_csv`,
the figure in :mod:`byogg.viz.pupil`, the command in ``byogg analyze pupil``):

- :mod:`~byogg.cogload.recording`: :class:`GazeRecording`, what every reader returns;
- :mod:`~byogg.cogload.ivt`: Tobii's I-VT fixation filter (registered as ``ivt`` in ``FIXATION_FILTER``);
- :mod:`~byogg.cogload.pupil`: pupil diameter per trial and eye on fixations, as % of each
  subject's baseline method;
- :mod:`~byogg.cogload.stats`: per-subject summaries, Mann-Whitney U tests, rank-biserial r;
- :mod:`~byogg.cogload.synthetic`: recordings with known truth (tests, demos).
"""

from byogg.cogload.ivt import FIXATION_FILTER, IVTConfig, IVTFilter, IVTResult, classify_ivt
from byogg.cogload.pupil import (
    EdgeTrim,
    EyePupil,
    PupilAnalysis,
    PupilConfig,
    SkippedTrial,
    TrialPupil,
    TrialSpec,
    analyze_pupil,
)
from byogg.cogload.recording import GazeEvent, GazeRecording, ReadReport
from byogg.cogload.stats import (
    MethodComparison,
    MethodSummary,
    compare_methods,
    condition_warnings,
    mann_whitney,
    summarise_methods,
)

__all__ = [
    "FIXATION_FILTER",
    "IVTConfig",
    "IVTFilter",
    "IVTResult",
    "classify_ivt",
    "EdgeTrim",
    "EyePupil",
    "PupilAnalysis",
    "PupilConfig",
    "SkippedTrial",
    "TrialPupil",
    "TrialSpec",
    "analyze_pupil",
    "GazeEvent",
    "GazeRecording",
    "ReadReport",
    "MethodComparison",
    "MethodSummary",
    "compare_methods",
    "condition_warnings",
    "mann_whitney",
    "summarise_methods",
]
