"""Plain-CSV pupil recordings, trial tables and the pupil analysis' output tables.

**Plain CSV recording** (header required; ``,``, ``;`` or tab separated; names are
case-insensitive; an empty cell, ``nan`` or ``NA`` is a missing value, a diameter <= 0 too)::

    t_s,pd_left_mm,pd_right_mm[,gaze direction columns][,fixation]

- time: ``t_s`` (also ``time_s``, ``timestamp_s``) or ``t_ms`` (``timestamp_ms``), the
  recording's clock;
- pupil: ``pd_left_mm``, ``pd_right_mm`` (also ``pupil_left_mm``, ``pupil_right_mm``);
- gaze direction, any one of: per eye ``gaze_dir_left_x/_y/_z`` and ``gaze_dir_right_x/_y/_z``
  (also ``gaze_direction_left_x``, ``gaze_left_x``, ...); binocular ``gaze_dir_x/_y/_z`` (also
  ``gaze_direction_x``, ``gaze_x/_y/_z``); or angles ``gaze_x_deg``, ``gaze_y_deg`` (horizontal and
  vertical, degrees, also ``gaze_azimuth_deg``/``gaze_elevation_deg``; converted to directions).
  Any unit vectors or vectors along the gaze work (only angles between them are used);
- fixation flag: ``fixation`` (also ``is_fixation``, ``fixation_flag``): 1/0, true/false,
  yes/no, or ``fixation``/``saccade``; or Pro Lab's ``eye_movement_type``.

**Trial table**, one of:

- byogg's: ``subject,method,trial,recording,start_s,stop_s`` (+ any columns, kept as extra,
  e.g. ``object``, ``outcome``). ``recording`` is a Glasses 3 folder, a ``.tsv`` export (``#name``
  for one recording of a multi-recording export) or a ``.csv``, relative to the table's folder
  (or absolute). ``start_s``/``stop_s`` are in the recording's clock; empty = recording start/end.
- the trial logger's own log (the authors' ``chrono`` module): ``Trial, Subject, Object, Outcome,
  Total Time, Start, Stop, Folder`` (wall-clock Start/Stop, one Glasses 3 recording per trial,
  started and stopped with the trial). The window is the first ``Total Time`` seconds of the
  recording in ``Folder`` (relative to ``recordings_dir``, default the log's folder). It has no
  method column unless one was added (``Method``); otherwise the method is given by the caller.
"""

from __future__ import annotations

import csv
import dataclasses
import io
import json
import math
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from byogg.cogload.pupil import SkippedTrial, TrialPupil, TrialSpec
from byogg.cogload.recording import GazeRecording, ReadReport, direction_from_angles
from byogg.errors import InputError
from byogg.io.atomic import write_text_atomic

__all__ = [
    "read_pupil_csv",
    "write_pupil_csv",
    "read_trial_table",
    "write_trial_table",
    "TRIAL_COLUMNS",
    "CHRONO_COLUMNS",
    "PUPIL_TRIALS_COLUMNS",
    "write_pupil_trials_csv",
    "write_rows_csv",
]

TRIAL_COLUMNS = ("subject", "method", "trial", "recording", "start_s", "stop_s")
CHRONO_COLUMNS = ("Trial", "Subject", "Object", "Outcome", "Total Time", "Start", "Stop", "Folder")

_MISSING = {"", "nan", "na", "n/a", "none", "null", "-"}
_TRUE = {"1", "true", "yes", "y", "t", "fixation"}
_FALSE = {"0", "false", "no", "n", "f", "saccade", "unclassified", "eyesnotfound"}


def _sniff(text: str) -> str:
    first = text.splitlines()[0] if text else ""
    if "\t" in first and "," not in first:
        return "\t"
    if ";" in first and "," not in first:
        return ";"
    return ","


def _read_table(path: Path) -> tuple[list[str], list[tuple[int, list[str]]]]:
    if not path.is_file():
        raise InputError(f"{path}: file not found")
    text = path.read_bytes().decode("utf-8-sig", errors="replace")
    if not text.strip():
        raise InputError(f"{path}: empty file")
    rows = list(csv.reader(io.StringIO(text), delimiter=_sniff(text)))
    header = [h.strip() for h in rows[0]]
    body = [(i, r) for i, r in enumerate(rows[1:], 2) if r and any(x.strip() for x in r)]
    return header, body


def _float(s: str) -> float:
    s = s.strip()
    if s.lower() in _MISSING:
        return math.nan
    if "," in s and "." not in s:
        s = s.replace(",", ".")
    return float(s)


def read_pupil_csv(path: str | Path) -> GazeRecording:
    """Read a plain-CSV recording (see the module docstring for the columns).

    Rows that cannot be parsed are skipped and counted; rows whose time is not after the
    previous one are dropped and counted.

    Raises:
        InputError: missing file, no time column, no pupil column, no valid row.
    """
    path = Path(path)
    header, body = _read_table(path)
    low = {h.lower(): i for i, h in enumerate(header)}

    def col(*names: str) -> int | None:
        for n in names:
            if n in low:
                return low[n]
        return None

    it_s = col("t_s", "time_s", "timestamp_s")
    it_ms = col("t_ms", "time_ms", "timestamp_ms")
    if it_s is None and it_ms is None:
        raise InputError(f"{path}: no time column; expected 't_s' (or 't_ms'), got {', '.join(header)}")
    it, tscale = (it_s, 1.0) if it_s is not None else (it_ms, 1e-3)
    ipl = col("pd_left_mm", "pupil_left_mm", "pupil_diameter_left_mm")
    ipr = col("pd_right_mm", "pupil_right_mm", "pupil_diameter_right_mm")
    if ipl is None and ipr is None:
        raise InputError(
            f"{path}: no pupil column; expected 'pd_left_mm' and/or 'pd_right_mm', got {', '.join(header)}"
        )

    def trio(prefixes: Iterable[str]) -> list[int] | None:
        for p in prefixes:
            idx = [col(f"{p}_{a}") for a in "xyz"]
            if None not in idx:
                return idx  # type: ignore[return-value]
        return None

    gl = trio(
        (
            "gaze_dir_left",
            "gaze_direction_left",
            "gazedirection_left",
            "gd_left",
            "gaze_left",
            "left_gaze_dir",
            "left_gaze_direction",
        )
    )
    gr = trio(
        (
            "gaze_dir_right",
            "gaze_direction_right",
            "gazedirection_right",
            "gd_right",
            "gaze_right",
            "right_gaze_dir",
            "right_gaze_direction",
        )
    )
    gc = trio(("gaze_dir", "gaze_direction", "gazedirection", "gd", "gaze"))
    ang = [
        col(
            "gaze_x_deg",
            "gaze_h_deg",
            "gaze_yaw_deg",
            "gaze_azimuth_deg",
            "gaze_az_deg",
            "yaw_deg",
            "azimuth_deg",
        ),
        col(
            "gaze_y_deg",
            "gaze_v_deg",
            "gaze_pitch_deg",
            "gaze_elevation_deg",
            "gaze_el_deg",
            "pitch_deg",
            "elevation_deg",
        ),
    ]
    ifx = col("fixation", "is_fixation", "fixation_flag", "eye_movement_type")

    n_corrupt, examples, n_records = 0, [], 0
    t, pl, pr, dl, dr, dc, an, fx = [], [], [], [], [], [], [], []
    nan3 = [math.nan] * 3

    def cell(row: list[str], i: int | None) -> str:
        return row[i] if i is not None and i < len(row) else ""

    for ln, row in body:
        n_records += 1
        try:
            if len(row) > len(header) or len(row) < len(header) - 1:
                raise ValueError(f"{len(row)} fields, the header has {len(header)}")
            ts = _float(cell(row, it)) * tscale
            if not math.isfinite(ts):
                raise ValueError("no time")
            vals = (
                _float(cell(row, ipl)),
                _float(cell(row, ipr)),
                [_float(cell(row, i)) for i in gl] if gl else nan3,
                [_float(cell(row, i)) for i in gr] if gr else nan3,
                [_float(cell(row, i)) for i in gc] if gc else nan3,
                [_float(cell(row, i)) for i in ang] if None not in ang else [math.nan, math.nan],
            )
            f = cell(row, ifx).strip().lower()
            if f and f not in _TRUE and f not in _FALSE and f not in _MISSING:
                raise ValueError(f"fixation flag {cell(row, ifx)!r} is not 1/0/true/false")
        except ValueError as exc:
            n_corrupt += 1
            if len(examples) < 5:
                examples.append(f"line {ln}: {exc}")
            continue
        t.append(ts)
        pl.append(vals[0])
        pr.append(vals[1])
        dl.append(vals[2])
        dr.append(vals[3])
        dc.append(vals[4])
        an.append(vals[5])
        fx.append(f in _TRUE)
    if not t:
        raise InputError(f"{path}: no valid rows" + (f" ({examples[0]})" if examples else ""))
    ta = np.asarray(t)
    keep = np.ones(len(ta), dtype=bool)
    last = -math.inf
    for i, v in enumerate(ta):  # keep the first of equal / decreasing times
        if v <= last:
            keep[i] = False
        else:
            last = v
    n_ooo = int((~keep).sum())
    msgs = []
    if not (gl or gr or gc) and None in ang and col("gaze_x") is not None and col("gaze_y") is not None:
        msgs.append(
            f"{path.name}: gaze_x/gaze_y without a z column or a unit are not used (name angles "
            f"gaze_x_deg/gaze_y_deg, or give gaze_x/_y/_z direction vectors)"
        )
    if n_ooo:
        msgs.append(f"{path.name}: {n_ooo} row(s) with a time not after the previous row dropped")
    pl_a, pr_a = np.asarray(pl)[keep], np.asarray(pr)[keep]
    pl_a[pl_a <= 0] = np.nan
    pr_a[pr_a <= 0] = np.nan
    dl_a, dr_a, dc_a = np.asarray(dl)[keep], np.asarray(dr)[keep], np.asarray(dc)[keep]
    if None not in ang and not gc:
        a = np.asarray(an)[keep]
        dc_a = direction_from_angles(a[:, 0], a[:, 1])
        gc = ang  # type: ignore[assignment]
    with np.errstate(invalid="ignore", divide="ignore"):
        dl_a = dl_a / np.linalg.norm(dl_a, axis=1, keepdims=True)
        dr_a = dr_a / np.linalg.norm(dr_a, axis=1, keepdims=True)
        dc_a = dc_a / np.linalg.norm(dc_a, axis=1, keepdims=True)
    empty = ~np.isfinite(pl_a) & ~np.isfinite(pr_a)
    rep = ReadReport(
        n_records=n_records,
        n_samples=int(keep.sum()),
        n_corrupt=n_corrupt,
        corrupt_examples=tuple(examples),
        n_empty=int(empty.sum()),
        n_left_missing=int((~np.isfinite(pl_a)).sum()),
        n_right_missing=int((~np.isfinite(pr_a)).sum()),
        n_out_of_order=n_ooo,
        messages=tuple(msgs),
    )
    return GazeRecording(
        t_s=ta[keep],
        pupil_left_mm=pl_a,
        pupil_right_mm=pr_a,
        gaze_dir_left=dl_a,
        gaze_dir_right=dr_a,
        gaze_dir_combined=dc_a if gc else None,
        fixation=np.asarray(fx, dtype=bool)[keep] if ifx is not None else None,
        source=str(path),
        format="csv",
        report=rep,
    )


def _fmt(v: Any, nd: int = 6) -> str:
    if v is None:
        return ""
    if isinstance(v, (bool, np.bool_)):
        return "1" if v else "0"
    if isinstance(v, (int, np.integer)):
        return str(int(v))
    if isinstance(v, (float, np.floating)):
        return f"{float(v):.{nd}f}".rstrip("0").rstrip(".") if math.isfinite(v) else ""
    return str(v)


def write_pupil_csv(
    path: str | Path,
    rec: GazeRecording,
    *,
    per_eye_directions: bool = True,
    fixation: np.ndarray | None = None,
) -> Path:
    """Write ``rec`` as a plain CSV (``t_s,pd_left_mm,pd_right_mm,gaze_dir_left_x..,gaze_dir_right_x..[,fixation]``).

    Args:
        path: output file.
        rec: the recording.
        per_eye_directions: write the per-eye directions (else the combined one, ``gaze_dir_x..``).
        fixation: (N,) bool flags to write (default: ``rec.fixation`` when present).
    """
    path = Path(path)
    fix = fixation if fixation is not None else rec.fixation
    cols = ["t_s", "pd_left_mm", "pd_right_mm"]
    if per_eye_directions:
        cols += [f"gaze_dir_{e}_{a}" for e in ("left", "right") for a in "xyz"]
    elif rec.gaze_dir_combined is not None:
        cols += [f"gaze_dir_{a}" for a in "xyz"]
    if fix is not None:
        cols.append("fixation")
    lines = [",".join(cols)]
    for i in range(len(rec)):
        v: list[Any] = [rec.t_s[i], rec.pupil_left_mm[i], rec.pupil_right_mm[i]]
        if per_eye_directions:
            v += list(rec.gaze_dir_left[i]) + list(rec.gaze_dir_right[i])
        elif rec.gaze_dir_combined is not None:
            v += list(rec.gaze_dir_combined[i])
        if fix is not None:
            v.append(bool(fix[i]))
        lines.append(",".join(_fmt(x) for x in v))
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return path


# ----------------------------------------------------------------------------- trial tables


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


def read_trial_table(
    path: str | Path, *, method: str | None = None, recordings_dir: str | Path | None = None
) -> tuple[list[TrialSpec], list[SkippedTrial], list[str]]:
    """Read a trial table (byogg's or the trial logger's, see the module docstring).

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
    header, body = _read_table(path)
    low = {h.lower(): i for i, h in enumerate(header)}
    specs: list[TrialSpec] = []
    skipped: list[SkippedTrial] = []
    msgs: list[str] = []
    is_ours = all(c in low for c in ("subject", "method", "trial", "recording")) or (
        method is not None and all(c in low for c in ("subject", "trial", "recording"))
    )
    is_chrono = not is_ours and all(c in low for c in ("trial", "subject", "folder"))
    if not is_ours and not is_chrono:
        raise InputError(
            f"{path}: not a trial table; expected the columns {','.join(TRIAL_COLUMNS)} or the trial logger's "
            f"{', '.join(CHRONO_COLUMNS)}; got {', '.join(header)}"
        )
    # byogg tables name recordings relative to the table; the logger's Folder is a name on the glasses' card
    base = Path(recordings_dir) if (recordings_dir is not None and is_chrono) else path.parent
    if is_chrono and "method" not in low and not method:
        raise InputError(
            f"{path}: the trial logger's CSV has no Method column; pass the method of its trials "
            f"(--method NAME)"
        )

    def cell(row: list[str], name: str) -> str:
        i = low.get(name)
        return row[i].strip() if i is not None and i < len(row) else ""

    known = {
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
    seen: dict[tuple[str, str, str], str] = {}
    for ln, row in body:
        origin = f"{path.name}:{ln}"
        extra = {h: row[i].strip() for i, h in enumerate(header) if h.lower() not in known and i < len(row)}
        subject, trial = cell(row, "subject"), cell(row, "trial")
        meth = cell(row, "method") or (method or "")
        problem = ""
        start: float | None = None
        stop: float | None = None
        if is_ours:
            rec_raw = cell(row, "recording")
            try:
                a, b = cell(row, "start_s"), cell(row, "stop_s")
                start = None if a.lower() in _MISSING else _float(a)
                stop = None if b.lower() in _MISSING else _float(b)
                if (start is not None and not math.isfinite(start)) or (
                    stop is not None and not math.isfinite(stop)
                ):
                    raise ValueError
            except ValueError:
                problem = f"start_s/stop_s {cell(row, 'start_s')!r}/{cell(row, 'stop_s')!r} are not numbers"
        else:
            rec_raw = _chrono_folder(cell(row, "folder"))
            start = None
            try:
                tt = cell(row, "total time")
                stop = _float(tt) if tt else _float(cell(row, "stop")) - _float(cell(row, "start"))
                if not math.isfinite(stop):
                    stop = None
            except ValueError:
                stop = None
                msgs.append(f"{origin}: no usable Total Time / Start / Stop; the whole recording is used")
            extra = {k.lower().replace(" ", "_"): v for k, v in extra.items()}
            extra.update({"start_wall": cell(row, "start"), "stop_wall": cell(row, "stop")})
            if not rec_raw:
                problem = (
                    "no recording folder (the trial logger writes none when a trial was auto-failed "
                    "after 600 s or recording was off)"
                )
        if not problem and not subject:
            problem = "empty subject"
        if not problem and not meth:
            problem = "empty method"
        if not problem and not trial:
            problem = "empty trial"
        if not problem and not rec_raw:
            problem = "empty recording"
        if not problem and start is not None and stop is not None and not stop > start:
            problem = f"stop_s ({stop:g}) is not after start_s ({start:g})"
        spec = TrialSpec(
            subject=subject,
            method=meth,
            trial=trial,
            recording=_resolve(rec_raw, base) if rec_raw else "",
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
            [s.subject, s.method, s.trial, rec, _fmt(s.start_s), _fmt(s.stop_s)]
            + [s.extra.get(k, "") for k in extras]
        )
    path.write_text(out.getvalue(), encoding="utf-8")
    return path


# ----------------------------------------------------------------------------- outputs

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
        w.writerow([_fmt(r.get(c)) for c in columns])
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
