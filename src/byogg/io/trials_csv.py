"""The ``trials.csv`` file of a user-trial study: its columns, writing rows, reading the table.

The columns and their order are a public contract. A ``trials.csv`` starts with the eight
:data:`TRIALS_CSV_COLUMNS` (``trial,subject,object,method,outcome,total_time_s,start_s,stop_s``),
which :func:`byogg.eval.trials.read_trials` needs; ``byogg sim trials`` writes the
:data:`EXTRA_COLUMNS` after them (components, failure reasons, what each trial did). Floats are
written with 4 decimals, a non-finite float as an empty field; one row per trial, ``\\n`` line ends.

Example:
    >>> ALL_COLUMNS[:3], len(ALL_COLUMNS)
    (('trial', 'subject', 'object'), 37)
"""

from __future__ import annotations

import csv
import io
import math
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

from byogg.errors import InputError
from byogg.io.atomic import write_text_atomic

__all__ = [
    "ALL_COLUMNS",
    "EXTRA_COLUMNS",
    "TRIALS_CSV_COLUMNS",
    "format_value",
    "parse_csv_rows",
    "read_csv_table",
    "write_trials_csv",
]

TRIALS_CSV_COLUMNS = ("trial", "subject", "object", "method", "outcome", "total_time_s", "start_s", "stop_s")
"""The columns every ``trials.csv`` starts with, in this order (what the analysis reads)."""

EXTRA_COLUMNS = (
    "failure_reason",
    "depth",
    "grasps",
    "odometry",
    "seed",
    "session_index",
    "t_first_emg_s",
    "t_trigger_s",
    "approach_s",
    "n_frames",
    "n_grasps",
    "cloud_samples",
    "searches",
    "wps_deg",
    "wfe_deg",
    "fingers_cmd",
    "switches",
    "missed_switches",
    "false_switches",
    "lift_m",
    "contacts",
    "wrap_stop",
    "grasp_error_m",
    "closing_axis_error_deg",
    "approach_error_deg",
    "aim_shift_m",
    "attempts",
    "attempt_failures",
    "wall_s",
)
"""The columns ``byogg sim trials`` writes after :data:`TRIALS_CSV_COLUMNS`, in this order."""

ALL_COLUMNS = TRIALS_CSV_COLUMNS + EXTRA_COLUMNS
"""Every column of a ``trials.csv`` written by ``byogg sim trials``, in order."""


def format_value(value: Any) -> Any:
    """A field as written: a float with 4 decimals (empty when not finite), anything else as it is."""
    if isinstance(value, float):
        return "" if not math.isfinite(value) else f"{value:.4f}"
    return value


def write_trials_csv(path: str | Path, rows: Iterable[Mapping[str, Any]]) -> Path:
    """Write ``rows`` (each a mapping holding every column of :data:`ALL_COLUMNS`) atomically, in the given
    order, under the header of :data:`ALL_COLUMNS`; returns ``path``.

    Raises:
        KeyError: a row lacks a column.
    """
    buf = io.StringIO()
    wr = csv.DictWriter(buf, fieldnames=list(ALL_COLUMNS), lineterminator="\n")
    wr.writeheader()
    for row in rows:
        wr.writerow({c: format_value(row[c]) for c in ALL_COLUMNS})
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    return write_text_atomic(path, buf.getvalue())


def read_csv_table(path: str | Path) -> tuple[list[str], list[list[str]]]:
    """The header row (as written; a line break inside a quoted header cell as the two characters ``\\n``) and
    the data rows of a trials CSV (a BOM is skipped).

    Raises:
        InputError: the file cannot be read, is not UTF-8 text, is empty, or has a field over the CSV
            field limit (:func:`parse_csv_rows`).
    """
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8-sig")
    except OSError as exc:
        raise InputError(f"{path}: cannot read ({exc.strerror})") from None
    except UnicodeDecodeError as exc:
        raise InputError(f"{path}: not UTF-8 text (byte {exc.start}); expected a CSV table") from None
    rows = parse_csv_rows(text, path)
    if not rows:
        raise InputError(f"{path}: empty file")
    return [h.replace("\r", "\\r").replace("\n", "\\n") for h in rows[0]], rows[1:]


def parse_csv_rows(text: str, path: str | Path, *, delimiter: str = ",") -> list[list[str]]:
    """The rows of CSV ``text`` (of the file ``path``, for the messages).

    Raises:
        InputError: a field over the ``csv`` module's field limit (128 KiB) or another CSV format error,
            naming the file and the line.
    """
    reader = csv.reader(io.StringIO(text), delimiter=delimiter)
    try:
        return list(reader)
    except csv.Error as exc:
        raise InputError(f"{path}:{reader.line_num}: not a CSV row ({exc})") from None
