"""The pupil analysis' output tables: ``pupil_trials.csv`` and any table of dict rows."""

from __future__ import annotations

import csv
import dataclasses
import io
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import Any

from byogg.cogload.pupil import SkippedTrial, TrialPupil
from byogg.io.atomic import write_text_atomic
from byogg.io.pupil_csv._cells import fmt

__all__ = ["PUPIL_TRIALS_COLUMNS", "dataclass_rows", "write_pupil_trials_csv", "write_rows_csv"]

PUPIL_TRIALS_COLUMNS = (
    "subject",
    "method",
    "trial",
    "pd_left_pct",
    "pd_right_pct",
    "fixation_fraction",
    "pd_left_mm",
    "pd_right_mm",
    "baseline_left_mm",
    "baseline_right_mm",
    "status",
    "n_samples",
    "n_used_left",
    "n_used_right",
    "n_missing_left",
    "n_missing_right",
    "n_not_fixation_left",
    "n_not_fixation_right",
    "n_near_blink_left",
    "n_near_blink_right",
    "n_edge_trim_left",
    "n_edge_trim_right",
    "n_out_of_range_left",
    "n_out_of_range_right",
    "no_value_reason_left",
    "no_value_reason_right",
    "n_fixations",
    "edge_trim_start_s",
    "edge_trim_end_s",
    "n_fixations_trim_bounded",
    "fixation_source",
    "start_s",
    "stop_s",
    "recording",
    "notes",
)


def write_rows_csv(path: str | Path, columns: Sequence[str], rows: Iterable[dict[str, Any]]) -> Path:
    """Write dict rows as CSV (NaN and None as empty cells, floats with up to 6 decimals)."""
    path = Path(path)
    out = io.StringIO()
    w = csv.writer(out, lineterminator="\n")
    w.writerow(columns)
    for r in rows:
        w.writerow([fmt(r.get(c)) for c in columns])
    return write_text_atomic(path, out.getvalue(), encoding="utf-8")


def _trial_row(t: TrialPupil, baselines: dict[str, Any]) -> dict[str, Any]:
    b = baselines.get(t.spec.subject)
    r: dict[str, Any] = {
        "subject": t.spec.subject,
        "method": t.spec.method,
        "trial": t.spec.trial,
        "pd_left_pct": t.pd_left_pct,
        "pd_right_pct": t.pd_right_pct,
        "fixation_fraction": t.fixation_fraction,
        "pd_left_mm": t.left.mm,
        "pd_right_mm": t.right.mm,
        "baseline_left_mm": b.left_mm if b else None,
        "baseline_right_mm": b.right_mm if b else None,
        "status": t.status if b else (t.status if t.status == "no_value" else "no_baseline"),
        "n_samples": t.n_samples,
        "n_fixations": t.n_fixations,
        "edge_trim_start_s": t.edge_trim_start_s,
        "edge_trim_end_s": t.edge_trim_end_s,
        "n_fixations_trim_bounded": t.n_fixations_trim_bounded,
        "fixation_source": t.fixation_source,
        "start_s": t.start_s,
        "stop_s": t.stop_s,
        "recording": t.spec.recording,
        "notes": "; ".join(t.notes),
    }
    for eye in ("left", "right"):
        e = getattr(t, eye)
        for k in ("n_used", "n_missing", "n_not_fixation", "n_near_blink", "n_edge_trim", "n_out_of_range"):
            r[f"{k}_{eye}"] = getattr(e, k)
        r[f"no_value_reason_{eye}"] = e.no_value_reason
    r.update(t.spec.extra)
    return r


def write_pupil_trials_csv(
    path: str | Path, trials: Sequence[TrialPupil], skipped: Sequence[SkippedTrial], baselines: dict[str, Any]
) -> Path:
    """Write ``pupil_trials.csv``: one row per trial-table row, analysed or skipped (``status``).

    Columns: :data:`PUPIL_TRIALS_COLUMNS` plus the table's extra columns (object, outcome, ...).
    Skipped rows have ``status=skipped``, empty values and the reason in ``notes``.
    """
    rows = [_trial_row(t, baselines) for t in trials]
    for s in skipped:
        rows.append(
            {
                "subject": s.spec.subject,
                "method": s.spec.method,
                "trial": s.spec.trial,
                "status": "skipped",
                "start_s": s.spec.start_s,
                "stop_s": s.spec.stop_s,
                "recording": s.spec.recording,
                "notes": s.reason,
                **s.spec.extra,
            }
        )
    extras = list(dict.fromkeys(k for r in rows for k in r if k not in PUPIL_TRIALS_COLUMNS))
    return write_rows_csv(path, list(PUPIL_TRIALS_COLUMNS) + extras, rows)


def dataclass_rows(items: Iterable[Any]) -> list[dict[str, Any]]:
    """Rows of dataclass instances as dicts."""
    return [dataclasses.asdict(x) for x in items]
