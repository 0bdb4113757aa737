"""What a study runs and what one trial gives: the trial plan, the row of ``trials.csv``, how a row ends.

Times are in the trial's simulated clock. ``start_s`` is the trigger (byogg) or the first EMG activity
(SSC); ``stop_s`` is the moment the lifted object's hold began (success) or the moment the trial was given
up; ``total_time_s = stop_s - start_s`` (the AGT of successful trials).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, fields
from typing import Any

import numpy as np

from byogg.errors import ConfigError
from byogg.sim.judge import JudgeResult
from byogg.sim.users import session_order

__all__ = [
    "ATTEMPT_COLUMNS",
    "TrialResult",
    "TrialSpec",
    "clear_attempt_columns",
    "end_row",
    "fail_row",
    "finish_row",
    "plan_trials",
    "subject_name",
]


@dataclass(frozen=True)
class TrialSpec:
    """One trial of a study: the global trial number (1-based), the subject, its place in the session."""

    trial: int
    subject: int
    session_index: int
    object: str
    seed: int


@dataclass
class TrialResult:
    """One row of ``trials.csv`` (the fields are :data:`byogg.io.trials_csv.ALL_COLUMNS`, in order)."""

    trial: int
    subject: str
    object: str
    method: str
    outcome: str
    total_time_s: float
    start_s: float
    stop_s: float
    failure_reason: str = ""
    depth: str = ""
    grasps: str = ""
    odometry: str = ""
    seed: int = 0
    session_index: int = 0
    t_first_emg_s: float = float("nan")
    t_trigger_s: float = float("nan")
    approach_s: float = float("nan")
    n_frames: int = 0
    n_grasps: int = 0
    cloud_samples: int = 0
    searches: int = 0
    wps_deg: float = float("nan")
    wfe_deg: float = float("nan")
    fingers_cmd: int = 0
    switches: int = 0
    missed_switches: int = 0
    false_switches: int = 0
    lift_m: float = float("nan")
    contacts: str = ""
    wrap_stop: str = ""
    grasp_error_m: float = float("nan")
    closing_axis_error_deg: float = float("nan")
    approach_error_deg: float = float("nan")
    aim_shift_m: float = float("nan")
    attempts: int = 0
    attempt_failures: str = ""
    wall_s: float = 0.0

    def row(self) -> dict[str, Any]:
        return asdict(self)


def subject_name(index: int) -> str:
    return f"S{index + 1}"


def plan_trials(
    n_subjects: int, trials_per_object: int, objects: tuple[str, ...], seed: int
) -> list[TrialSpec]:
    """Every trial of the study, in the subjects' session orders (random order, no object twice in a row)."""
    if n_subjects < 1 or trials_per_object < 1:
        raise ConfigError(
            f"study.subjects/trials_per_object: expected >= 1, got {n_subjects}, {trials_per_object}"
        )
    specs = []
    n = 0
    for s in range(n_subjects):
        order = session_order(
            tuple(objects), trials_per_object, np.random.default_rng([int(seed), s, 104729])
        )
        for i, o in enumerate(order):
            n += 1
            specs.append(TrialSpec(trial=n, subject=s, session_index=i, object=o, seed=int(seed)))
    return specs


def fail_row(res: TrialResult, reason: str, t: float) -> TrialResult:
    """``res`` ended as a failure for ``reason`` at trial time ``t``."""
    res.outcome = "fail"
    res.failure_reason = reason
    res.stop_s = float(t)
    res.total_time_s = float(t - res.start_s) if math.isfinite(res.start_s) else float("nan")
    return res


def finish_row(res: TrialResult, j: JudgeResult) -> TrialResult:
    """``res`` ended with the judge's result ``j`` (a success: the hold began at ``j.t_lifted_s``)."""
    res.lift_m = float(j.lift_m)
    res.contacts = ";".join(c.replace("hannes_", "") for c in j.contacts)
    if j.success:
        res.outcome = "success"
        res.stop_s = float(j.t_lifted_s)
        res.total_time_s = float(j.t_lifted_s - res.start_s)
        return res
    return fail_row(res, "judge: " + j.reason, j.t_lifted_s)


def end_row(res: TrialResult, out: JudgeResult | str, t: float) -> TrialResult:
    """The finished row of an attempt that was judged, or that ended at time ``t`` with failure reason ``out``."""
    return finish_row(res, out) if isinstance(out, JudgeResult) else fail_row(res, out, t)


#: The columns of ``trials.csv`` that describe one attempt (cleared before a new trigger, so that they describe
#: the last attempt only).
ATTEMPT_COLUMNS = (
    "approach_s", "n_frames", "n_grasps", "cloud_samples", "searches", "wps_deg", "wfe_deg", "fingers_cmd", "lift_m",
    "contacts", "wrap_stop", "grasp_error_m", "closing_axis_error_deg", "approach_error_deg", "aim_shift_m",
)  # fmt: skip


def clear_attempt_columns(res: TrialResult) -> None:
    """Reset the :data:`ATTEMPT_COLUMNS` of ``res`` to their defaults (a new attempt begins)."""
    defaults = {f.name: f.default for f in fields(TrialResult)}
    for name in ATTEMPT_COLUMNS:
        setattr(res, name, defaults[name])
