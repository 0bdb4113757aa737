"""What a replay produced: the processed frames' poses and the run's outcome (written by :mod:`byogg.run.outputs`)."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from byogg.pipeline import Reference
from byogg.types import HandCommand, RgbFrame

__all__ = ["FramePose", "RunResult"]


@dataclass(frozen=True)
class FramePose:
    """The odometry output of one processed frame (F0 included)."""

    index: int
    timestamp_s: float
    T_world_cam: NDArray[np.float64]
    tracking_ok: bool
    candidate: int | None
    distance_m: float


@dataclass
class RunResult:
    """Everything a replay produced (written by :func:`byogg.run.outputs.write_run`)."""

    status: str
    trigger_frame: int | None
    grasp_frame: int | None
    reference: Reference | None
    poses: list[FramePose]
    selected: int | None
    command: HandCommand | None
    timings_ms: dict[str, float | None]
    components: dict[str, str]
    first_frame: RgbFrame | None = None
    hand_log: list[dict[str, Any]] = field(default_factory=list)
    transitions: list[dict[str, Any]] = field(default_factory=list)
    n_frames: int = 0
    searches: int = 0
    selection_rule: str | None = None
    executable_preferred: bool | None = None

    @property
    def last_candidate(self) -> int | None:
        for p in reversed(self.poses):
            if p.candidate is not None:
                return p.candidate
        return None
