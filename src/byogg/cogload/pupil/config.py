"""Configuration of the pupil analysis: how samples are selected and summarised per trial."""

from __future__ import annotations

from dataclasses import dataclass, field

from byogg.cogload.ivt import IVTConfig
from byogg.validate import check_int, check_one_of, check_pair, check_range, fail

__all__ = ["FIXATION_SOURCES", "STATISTICS", "PupilConfig"]

FIXATION_SOURCES = ("auto", "recording", "ivt", "none")
STATISTICS = ("median", "mean")


@dataclass(frozen=True, slots=True, kw_only=True)
class PupilConfig:
    """How pupil samples are selected and summarised per trial.

    Attributes:
        fixations: ``auto`` (the recording's own classification when present, else I-VT),
            ``recording`` (require the recording's own), ``ivt`` (always run I-VT) or ``none``
            (use every valid sample: the analysis that ignores fixations, for comparison).
        ivt: I-VT parameters (Tobii's defaults).
        statistic: per-trial summary of the usable samples, ``median`` (default, robust to the
            few artefact samples that survive) or ``mean``.
        blink_margin_s: usable samples must be farther than this from a missing or implausible
            pupil sample of the same eye (0 = off). 0.1 s follows the usual pupillometry
            practice of removing ~100 ms around blinks (e.g. Kret & Sjak-Shie 2019).
        fixation_edge_trim_s: drop this much from both ends of every fixation; None (default) =
            estimate it from the data (:func:`estimate_edge_trim`: the pupil at each sample after
            the onset and before the offset of the study's long fixations, relative to the same
            fixation's middle, shows how long saccade artefacts last into fixations), 0 = off.
            Estimated or fixed, the trim of each fixation is bounded by
            ``max_edge_trim_frac`` and ``min_fixation_samples_kept``.
        max_edge_trim_s: the largest trim the estimate may choose (per end).
        max_edge_trim_frac: the trim takes at most this fraction of each fixation's samples (both
            ends together); 0.5 keeps at least half of every fixation.
        min_fixation_samples_kept: and keeps at least this many samples of each fixation (all of a
            shorter one): a trim never empties a fixation.
        pupil_min_mm: smallest plausible diameter (Kret & Sjak-Shie 2019: 1.5 mm).
        pupil_max_mm: largest plausible diameter (Kret & Sjak-Shie 2019: 9 mm).
        min_samples: fewer usable samples than this in a trial gives no value for that eye.
    """

    fixations: str = "auto"
    ivt: IVTConfig = field(default_factory=IVTConfig)
    statistic: str = "median"
    blink_margin_s: float = 0.1
    fixation_edge_trim_s: float | None = None
    max_edge_trim_s: float = 0.15
    max_edge_trim_frac: float = 0.5
    min_fixation_samples_kept: int = 3
    pupil_min_mm: float = 1.5
    pupil_max_mm: float = 9.0
    min_samples: int = 10

    def __post_init__(self) -> None:
        check_one_of("PupilConfig.fixations", self.fixations, FIXATION_SOURCES)
        check_one_of("PupilConfig.statistic", self.statistic, STATISTICS)
        if not isinstance(self.ivt, IVTConfig):
            fail("PupilConfig.ivt", "an IVTConfig", type(self.ivt).__name__)
        for name in ("blink_margin_s", "fixation_edge_trim_s", "max_edge_trim_s"):
            v = getattr(self, name)
            if name == "fixation_edge_trim_s" and v is None:
                continue
            check_range(f"PupilConfig.{name}", v, 0.0, 5.0, unit="s")
        check_range("PupilConfig.max_edge_trim_frac", self.max_edge_trim_frac, 0.0, 1.0, hi_open=True)
        check_int("PupilConfig.min_fixation_samples_kept", self.min_fixation_samples_kept, min_value=1)
        check_pair(
            "PupilConfig.pupil_min_mm/pupil_max_mm",
            (self.pupil_min_mm, self.pupil_max_mm),
            lo=0.0,
            hi=20.0,
            strict=True,
            unit="mm",
        )
        check_int("PupilConfig.min_samples", self.min_samples, min_value=1)
