"""Trial tables: which window of which recording is which trial (the formats are in :mod:`byogg.io.pupil_csv`)."""

from __future__ import annotations

import csv
import io
import json
import math
from collections.abc import Sequence
from pathlib import Path

from byogg.cogload.pupil import SkippedTrial, TrialSpec
from byogg.errors import InputError
from byogg.io.pupil_csv._cells import MISSING, fmt, parse_float, read_table

__all__ = ["CHRONO_COLUMNS", "TRIAL_COLUMNS", "read_trial_table", "write_trial_table"]

TRIAL_COLUMNS = ("subject", "method", "trial", "recording", "start_s", "stop_s")
CHRONO_COLUMNS = ("Trial", "Subject", "Object", "Outcome", "Total Time", "Start", "Stop", "Folder")

_KNOWN = {
    "subject",
    "method",
    "trial",
    "recording",
    "start_s",
    "stop_s",
    "folder",
    "total time",
    "start",
    "stop",
}
"""Columns read into a TrialSpec's fields (in lower case); the others are kept as ``extra``."""


def _resolve(rec: str, base: Path) -> str:
    rec = rec.strip()
    frag = ""
    p = Path(rec)
    if "#" in rec and not (base / rec).exists() and not p.exists():
        rec, frag = rec.split("#", 1)
        frag = "#" + frag
        p = Path(rec)
    full = p if p.is_absolute() else base / p
    return str(full.resolve()) + frag


def _chrono_folder(s: str) -> str:
    s = (s or "").strip()
    if s.startswith('"') or s.startswith("["):
        try:
            v = json.loads(s)
            s = v[0] if isinstance(v, list) and v else v
        except ValueError:
            s = s.strip('"')
    return "" if s is None else str(s).strip().strip('"')


def _cell(row: list[str], low: dict[str, int], name: str) -> str:
    i = low.get(name)
    return row[i].strip() if i is not None and i < len(row) else ""


def _ours_window(row: list[str], low: dict[str, int]) -> tuple[float | None, float | None, str]:
    """(start_s, stop_s, problem) of a byogg table row; an empty cell is None (the recording's start / end).

    With a problem, the values parsed before it are kept (they are shown with the skipped row).
    """
    start: float | None = None
    stop: float | None = None
    try:
        a, b = _cell(row, low, "start_s"), _cell(row, low, "stop_s")
        start = None if a.lower() in MISSING else parse_float(a)
        stop = None if b.lower() in MISSING else parse_float(b)
        if (start is not None and not math.isfinite(start)) or (stop is not None and not math.isfinite(stop)):
            raise ValueError
    except ValueError:
        problem = (
            f"start_s/stop_s {_cell(row, low, 'start_s')!r}/{_cell(row, low, 'stop_s')!r} are not numbers"
        )
        return start, stop, problem
    return start, stop, ""


def _chrono_stop(row: list[str], low: dict[str, int], origin: str, msgs: list[str]) -> float | None:
    """The window end of a trial logger row: its Total Time (or Stop - Start); None (whole recording) if neither."""
    try:
        tt = _cell(row, low, "total time")
        stop = (
            parse_float(tt)
            if tt
            else parse_float(_cell(row, low, "stop")) - parse_float(_cell(row, low, "start"))
        )
        return stop if math.isfinite(stop) else None
    except ValueError:
        msgs.append(f"{origin}: no usable Total Time / Start / Stop; the whole recording is used")
        return None


def _row_problem(
    subject: str, method: str, trial: str, recording: str, start: float | None, stop: float | None
) -> str:
    """Why a row with these fields cannot be analysed ("" when it can)."""
    if not subject:
        return "empty subject"
    if not method:
        return "empty method"
    if not trial:
        return "empty trial"
    if not recording:
        return "empty recording"
    if "\0" in recording:
        return "recording path holds a NUL byte"
    if start is not None and stop is not None and not stop > start:
        return f"stop_s ({stop:g}) is not after start_s ({start:g})"
    return ""


def _table_kind(path: Path, header: list[str], low: dict[str, int], method: str | None) -> bool:
    """True for byogg's table, False for the trial logger's; InputError for neither, or a logger CSV without method."""
    is_ours = all(c in low for c in ("subject", "method", "trial", "recording")) or (
        method is not None and all(c in low for c in ("subject", "trial", "recording"))
    )
    is_chrono = not is_ours and all(c in low for c in ("trial", "subject", "folder"))
    if not is_ours and not is_chrono:
        raise InputError(
            f"{path}: not a trial table; expected the columns {','.join(TRIAL_COLUMNS)} or the trial logger's "
            f"{', '.join(CHRONO_COLUMNS)}; got {', '.join(header)}"
        )
    if is_chrono and "method" not in low and not method:
        raise InputError(
            f"{path}: the trial logger's CSV has no Method column; pass the method of its trials "
            f"(--method NAME)"
        )
    return is_ours


def read_trial_table(
    path: str | Path, *, method: str | None = None, recordings_dir: str | Path | None = None
) -> tuple[list[TrialSpec], list[SkippedTrial], list[str]]:
    """Read a trial table (byogg's or the trial logger's, the formats are in :mod:`byogg.io.pupil_csv`).

    Args:
        path: the table.
        method: method of every trial of a logger CSV that has no ``Method`` column (also used
            for a byogg table whose ``method`` cell is empty).
        recordings_dir: where the recording folders of a trial-logger CSV are (default: the CSV's
            folder); byogg tables always name recordings relative to the table.

    Returns:
        (trials, rows that cannot be used with their reason, messages).

    Raises:
        InputError: missing file, unknown columns, a logger CSV without method and no ``method``.
    """
    path = Path(path)
    header, body = read_table(path)
    low = {h.lower(): i for i, h in enumerate(header)}
    specs: list[TrialSpec] = []
    skipped: list[SkippedTrial] = []
    msgs: list[str] = []
    is_ours = _table_kind(path, header, low, method)
    # byogg tables name recordings relative to the table; the logger's Folder is a name on the glasses' card
    base = Path(recordings_dir) if (recordings_dir is not None and not is_ours) else path.parent
    seen: dict[tuple[str, str, str], str] = {}
    for ln, row in body:
        origin = f"{path.name}:{ln}"
        extra = {h: row[i].strip() for i, h in enumerate(header) if h.lower() not in _KNOWN and i < len(row)}
        subject, trial = _cell(row, low, "subject"), _cell(row, low, "trial")
        meth = _cell(row, low, "method") or (method or "")
        if is_ours:
            rec_raw = _cell(row, low, "recording")
            start, stop, problem = _ours_window(row, low)
        else:
            rec_raw = _chrono_folder(_cell(row, low, "folder"))
            start, stop, problem = None, _chrono_stop(row, low, origin, msgs), ""
            extra = {k.lower().replace(" ", "_"): v for k, v in extra.items()}
            extra.update({"start_wall": _cell(row, low, "start"), "stop_wall": _cell(row, low, "stop")})
            if not rec_raw:
                problem = (
                    "no recording folder (the trial logger writes none when a trial was auto-failed "
                    "after 600 s or recording was off)"
                )
        problem = problem or _row_problem(subject, meth, trial, rec_raw, start, stop)
        spec = TrialSpec(
            subject=subject,
            method=meth,
            trial=trial,
            recording=_resolve(rec_raw, base) if rec_raw and "\0" not in rec_raw else rec_raw,
            start_s=start,
            stop_s=stop,
            extra=extra,
            origin=origin,
        )
        if problem:
            skipped.append(SkippedTrial(spec=spec, reason=f"{origin}: {problem}"))
            continue
        k = (subject, meth, trial)
        if k in seen:
            msgs.append(
                f"{origin}: subject {subject}, method {meth}, trial {trial} also at {seen[k]}; both kept"
            )
        else:
            seen[k] = origin
        specs.append(spec)
    return specs, skipped, msgs


def write_trial_table(
    path: str | Path, specs: Sequence[TrialSpec], *, relative_to: str | Path | None = None
) -> Path:
    """Write byogg's trial table (``subject,method,trial,recording,start_s,stop_s`` + extra columns)."""
    path = Path(path)
    base = Path(relative_to) if relative_to is not None else path.parent
    extras = list(dict.fromkeys(k for s in specs for k in s.extra))
    out = io.StringIO()
    w = csv.writer(out, lineterminator="\n")
    w.writerow(list(TRIAL_COLUMNS) + extras)
    for s in specs:
        rec = s.recording
        try:
            rec = str(Path(rec).relative_to(base.resolve())) if Path(rec).is_absolute() else rec
        except ValueError:
            pass
        w.writerow(
            [s.subject, s.method, s.trial, rec, fmt(s.start_s), fmt(s.stop_s)]
            + [s.extra.get(k, "") for k in extras]
        )
    path.write_text(out.getvalue(), encoding="utf-8")
    return path
