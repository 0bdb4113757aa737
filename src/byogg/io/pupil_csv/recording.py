"""Plain-CSV pupil recordings (the columns are described in :mod:`byogg.io.pupil_csv`), read and written."""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from byogg.cogload.recording import GazeRecording, ReadReport, direction_from_angles
from byogg.errors import InputError
from byogg.io.pupil_csv._cells import FALSE, MISSING, TRUE, fmt, parse_float, read_table

__all__ = ["read_pupil_csv", "write_pupil_csv"]

_DIR_LEFT = (
    "gaze_dir_left",
    "gaze_direction_left",
    "gazedirection_left",
    "gd_left",
    "gaze_left",
    "left_gaze_dir",
    "left_gaze_direction",
)
_DIR_RIGHT = (
    "gaze_dir_right",
    "gaze_direction_right",
    "gazedirection_right",
    "gd_right",
    "gaze_right",
    "right_gaze_dir",
    "right_gaze_direction",
)
_DIR_COMBINED = ("gaze_dir", "gaze_direction", "gazedirection", "gd", "gaze")
_ANGLE_X = (
    "gaze_x_deg",
    "gaze_h_deg",
    "gaze_yaw_deg",
    "gaze_azimuth_deg",
    "gaze_az_deg",
    "yaw_deg",
    "azimuth_deg",
)
_ANGLE_Y = (
    "gaze_y_deg",
    "gaze_v_deg",
    "gaze_pitch_deg",
    "gaze_elevation_deg",
    "gaze_el_deg",
    "pitch_deg",
    "elevation_deg",
)


@dataclass(frozen=True, slots=True)
class _Columns:
    """Column indices of a plain-CSV recording (None: absent)."""

    time: int
    time_scale: float  # seconds per unit of the time column
    pupil_left: int | None
    pupil_right: int | None
    dir_left: list[int] | None  # x, y, z
    dir_right: list[int] | None
    dir_combined: list[int] | None
    angles: list[int | None]  # horizontal, vertical (degrees)
    fixation: int | None
    bare_gaze_xy: bool  # gaze_x and gaze_y columns exist (not used without z or a unit)


def _columns(path: Path, header: list[str]) -> _Columns:
    """Find the columns by their (case-insensitive) names; InputError without a time or pupil column."""
    low = {h.lower(): i for i, h in enumerate(header)}

    def col(*names: str) -> int | None:
        for n in names:
            if n in low:
                return low[n]
        return None

    def trio(prefixes: Iterable[str]) -> list[int] | None:
        for p in prefixes:
            idx = [col(f"{p}_{a}") for a in "xyz"]
            if None not in idx:
                return idx  # type: ignore[return-value]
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
    assert it is not None
    return _Columns(
        time=it,
        time_scale=tscale,
        pupil_left=ipl,
        pupil_right=ipr,
        dir_left=trio(_DIR_LEFT),
        dir_right=trio(_DIR_RIGHT),
        dir_combined=trio(_DIR_COMBINED),
        angles=[col(*_ANGLE_X), col(*_ANGLE_Y)],
        fixation=col("fixation", "is_fixation", "fixation_flag", "eye_movement_type"),
        bare_gaze_xy=col("gaze_x") is not None and col("gaze_y") is not None,
    )


@dataclass(slots=True)
class _Rows:
    """The values of the rows that parse, in file order, and the count of those that do not."""

    t: list[float] = field(default_factory=list)
    pl: list[float] = field(default_factory=list)
    pr: list[float] = field(default_factory=list)
    dl: list[list[float]] = field(default_factory=list)
    dr: list[list[float]] = field(default_factory=list)
    dc: list[list[float]] = field(default_factory=list)
    angles: list[list[float]] = field(default_factory=list)
    fixation: list[bool] = field(default_factory=list)
    n_records: int = 0
    n_corrupt: int = 0
    examples: list[str] = field(default_factory=list)


def _parse_rows(header: list[str], body: list[tuple[int, list[str]]], cols: _Columns) -> _Rows:
    out = _Rows()
    nan3 = [math.nan] * 3
    gl, gr, gc, ang, ifx = cols.dir_left, cols.dir_right, cols.dir_combined, cols.angles, cols.fixation

    def cell(row: list[str], i: int | None) -> str:
        return row[i] if i is not None and i < len(row) else ""

    for ln, row in body:
        out.n_records += 1
        try:
            if len(row) > len(header) or len(row) < len(header) - 1:
                raise ValueError(f"{len(row)} fields, the header has {len(header)}")
            ts = parse_float(cell(row, cols.time)) * cols.time_scale
            if not math.isfinite(ts):
                raise ValueError("no time")
            vals = (
                parse_float(cell(row, cols.pupil_left)),
                parse_float(cell(row, cols.pupil_right)),
                [parse_float(cell(row, i)) for i in gl] if gl else nan3,
                [parse_float(cell(row, i)) for i in gr] if gr else nan3,
                [parse_float(cell(row, i)) for i in gc] if gc else nan3,
                [parse_float(cell(row, i)) for i in ang] if None not in ang else [math.nan, math.nan],
            )
            f = cell(row, ifx).strip().lower()
            if f and f not in TRUE and f not in FALSE and f not in MISSING:
                raise ValueError(f"fixation flag {cell(row, ifx)!r} is not 1/0/true/false")
        except ValueError as exc:
            out.n_corrupt += 1
            if len(out.examples) < 5:
                out.examples.append(f"line {ln}: {exc}")
            continue
        out.t.append(ts)
        out.pl.append(vals[0])
        out.pr.append(vals[1])
        out.dl.append(vals[2])
        out.dr.append(vals[3])
        out.dc.append(vals[4])
        out.angles.append(vals[5])
        out.fixation.append(f in TRUE)
    return out


def read_pupil_csv(path: str | Path) -> GazeRecording:
    """Read a plain-CSV recording (see :mod:`byogg.io.pupil_csv` for the columns).

    Rows that cannot be parsed are skipped and counted; rows whose time is not after the
    previous one are dropped and counted.

    Raises:
        InputError: missing file, no time column, no pupil column, no valid row.
    """
    path = Path(path)
    header, body = read_table(path)
    cols = _columns(path, header)
    rows = _parse_rows(header, body, cols)
    if not rows.t:
        raise InputError(f"{path}: no valid rows" + (f" ({rows.examples[0]})" if rows.examples else ""))
    ta = np.asarray(rows.t)
    keep = np.ones(len(ta), dtype=bool)
    last = -math.inf
    for i, v in enumerate(ta):  # keep the first of equal / decreasing times
        if v <= last:
            keep[i] = False
        else:
            last = v
    n_ooo = int((~keep).sum())
    msgs = []
    has_angles = None not in cols.angles
    if not (cols.dir_left or cols.dir_right or cols.dir_combined) and not has_angles and cols.bare_gaze_xy:
        msgs.append(
            f"{path.name}: gaze_x/gaze_y without a z column or a unit are not used (name angles "
            f"gaze_x_deg/gaze_y_deg, or give gaze_x/_y/_z direction vectors)"
        )
    if n_ooo:
        msgs.append(f"{path.name}: {n_ooo} row(s) with a time not after the previous row dropped")
    pl_a, pr_a = np.asarray(rows.pl)[keep], np.asarray(rows.pr)[keep]
    pl_a[pl_a <= 0] = np.nan
    pr_a[pr_a <= 0] = np.nan
    dl_a, dr_a, dc_a = np.asarray(rows.dl)[keep], np.asarray(rows.dr)[keep], np.asarray(rows.dc)[keep]
    has_combined = bool(cols.dir_combined)
    if has_angles and not has_combined:
        a = np.asarray(rows.angles)[keep]
        dc_a = direction_from_angles(a[:, 0], a[:, 1])
        has_combined = True
    with np.errstate(invalid="ignore", divide="ignore"):
        dl_a = dl_a / np.linalg.norm(dl_a, axis=1, keepdims=True)
        dr_a = dr_a / np.linalg.norm(dr_a, axis=1, keepdims=True)
        dc_a = dc_a / np.linalg.norm(dc_a, axis=1, keepdims=True)
    empty = ~np.isfinite(pl_a) & ~np.isfinite(pr_a)
    rep = ReadReport(
        n_records=rows.n_records,
        n_samples=int(keep.sum()),
        n_corrupt=rows.n_corrupt,
        corrupt_examples=tuple(rows.examples),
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
        gaze_dir_combined=dc_a if has_combined else None,
        fixation=np.asarray(rows.fixation, dtype=bool)[keep] if cols.fixation is not None else None,
        source=str(path),
        format="csv",
        report=rep,
    )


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
        lines.append(",".join(fmt(x) for x in v))
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return path
