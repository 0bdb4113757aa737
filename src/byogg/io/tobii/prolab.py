"""Tobii Pro Lab data exports (tab-separated), read and written.

Columns: ``Recording timestamp`` (unit in brackets or guessed), ``Pupil diameter left/right``,
``Validity left/right``, ``Gaze direction left/right X/Y/Z`` or ``Gaze point 3D X/Y/Z``, ``Eye
movement type`` (Fixation / Saccade / Unclassified / EyesNotFound) when exported, ``Sensor``
(non eye-tracker rows are skipped and counted), ``Recording name`` (an export with several
recordings is addressed as ``export.tsv#Recording name``). Decimal commas are accepted.
"""

from __future__ import annotations

import functools
import logging
import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from byogg.cogload.recording import GazeEvent, GazeRecording
from byogg.errors import InputError
from byogg.io.tobii._tally import Counter
from byogg.io.trials_csv import parse_csv_rows

__all__ = ["read_prolab_tsv", "write_prolab_tsv"]

logger = logging.getLogger(__name__)


def _header_key(h: str) -> tuple[str, str]:
    """'Recording timestamp [μs]' -> ('recording timestamp', 'μs')."""
    h = h.strip().lstrip("\ufeff")
    unit = ""
    if h.endswith("]") and "[" in h:
        h, unit = h[: h.rindex("[")], h[h.rindex("[") + 1 : -1]
    return " ".join(h.lower().split()), unit.strip()


def _tsv_num(s: str | None) -> float:
    if s is None:
        return math.nan
    s = s.strip()
    if not s:
        return math.nan
    if "," in s and "." not in s:
        s = s.replace(",", ".")
    return float(s)


@functools.lru_cache(maxsize=4)
def _tsv_rows(path: str, mtime_ns: int, size: int) -> tuple[list[str] | None, tuple[list[str], ...]]:
    """Header and non-empty rows of a TSV (cached: a multi-recording export is parsed once)."""
    text = Path(path).read_bytes().decode("utf-8-sig", errors="replace")
    rows = parse_csv_rows(text, path, delimiter="\t")
    header = rows[0] if rows else None
    return header, tuple(r for r in rows[1:] if r and any(x.strip() for x in r))


@dataclass(frozen=True, slots=True)
class _Columns:
    """Column indices of a Pro Lab export (None: not exported)."""

    time: int
    time_unit: str  # lower case, "" when the header gives none
    pupil: tuple[int | None, int | None]  # left, right
    validity: tuple[int | None, int | None]
    dir_left: list[int | None]  # X, Y, Z
    dir_right: list[int | None]
    gaze3d: list[int | None]
    movement: int | None
    sensor: int | None
    event: int | None
    recording: int | None
    participant: int | None


def _columns(path: Path, header: list[str]) -> _Columns:
    """Find the columns a reader needs; InputError without a timestamp or pupil column."""
    keys = [_header_key(h) for h in header]
    col = {k: i for i, (k, _) in enumerate(keys)}
    unit = {k: u for k, u in keys}

    def find(*names: str) -> int | None:
        for n in names:
            if n in col:
                return col[n]
        return None

    it = find("recording timestamp", "eyetracker timestamp", "timestamp")
    if it is None:
        raise InputError(
            f"{path}: no 'Recording timestamp' column; is this a Tobii Pro Lab data export? "
            f"(columns: {', '.join(header[:8])}...)"
        )
    ipl, ipr = find("pupil diameter left"), find("pupil diameter right")
    if ipl is None and ipr is None:
        raise InputError(f"{path}: no 'Pupil diameter left/right' columns; export them from Pro Lab")
    return _Columns(
        time=it,
        time_unit=unit[keys[it][0]].lower(),
        pupil=(ipl, ipr),
        validity=(find("validity left"), find("validity right")),
        dir_left=[find(f"gaze direction left {a}") for a in "xyz"],
        dir_right=[find(f"gaze direction right {a}") for a in "xyz"],
        gaze3d=[find(f"gaze point 3d {a}") for a in "xyz"],
        movement=find("eye movement type"),
        sensor=find("sensor"),
        event=find("event"),
        recording=find("recording name"),
        participant=find("participant name"),
    )


def _recording_names(
    path: Path, rows: Sequence[list[str]], irn: int | None, recording_name: str | None
) -> dict[str, int]:
    """Rows per ``Recording name``; InputError when a name is needed and missing or unknown."""
    names_seen: dict[str, int] = {}
    for row in rows:
        if irn is not None and irn < len(row) and row[irn].strip():
            names_seen[row[irn]] = names_seen.get(row[irn], 0) + 1
    if irn is not None and len(names_seen) > 1 and recording_name is None:
        raise InputError(
            f"{path}: the export holds {len(names_seen)} recordings ({', '.join(sorted(names_seen))}); "
            f"name one as '{path.name}#RECORDING NAME'"
        )
    if recording_name is not None:
        if irn is None or recording_name not in names_seen:
            raise InputError(
                f"{path}: no recording named {recording_name!r} "
                f"(recordings: {', '.join(sorted(names_seen)) or 'no Recording name column'})"
            )
    return names_seen


@dataclass(slots=True)
class _Samples:
    """Per-sample values of the eye-tracker rows, in file order."""

    t: list[float]
    pl: list[float]
    pr: list[float]
    dl: list[list[float]]
    dr: list[list[float]]
    g3: list[list[float]]
    fx: list[bool]
    events: list[GazeEvent]
    participant: str


def _read_rows(
    header: list[str], rows: Sequence[list[str]], cols: _Columns, recording_name: str | None, c: Counter
) -> _Samples:
    """The eye-tracker samples of the rows (of ``recording_name`` only, when given); bad rows are counted in ``c``."""
    out = _Samples([], [], [], [], [], [], [], [], "")
    nan3 = [math.nan] * 3
    ipl, ipr = cols.pupil
    irn = cols.recording

    def get(row: list[str], i: int | None) -> str:
        return row[i] if i is not None and i < len(row) else ""

    for ln, row in enumerate(rows, 2):
        if recording_name is not None and get(row, irn).strip() and get(row, irn) != recording_name:
            continue  # another recording of the export
        c.records += 1
        if abs(len(row) - len(header)) > 1:
            c.bad(f"row {ln}", f"{len(row)} fields, the header has {len(header)}")
            continue
        sensor = get(row, cols.sensor).strip().lower()
        try:
            ts = _tsv_num(get(row, cols.time))
        except ValueError:
            c.bad(f"row {ln}", f"timestamp {get(row, cols.time)!r} is not a number")
            continue
        if sensor and "eye" not in sensor:
            c.other += 1
            continue
        ev = get(row, cols.event).strip()
        if not sensor and ev and not get(row, ipl).strip() and not get(row, ipr).strip():
            if math.isfinite(ts):
                out.events.append(GazeEvent(ts, ev, None))
            c.other += 1
            continue
        try:
            if not math.isfinite(ts):
                raise ValueError("no timestamp")
            p_l, p_r = _tsv_num(get(row, ipl)), _tsv_num(get(row, ipr))
            d_l = [_tsv_num(get(row, i)) for i in cols.dir_left] if None not in cols.dir_left else nan3
            d_r = [_tsv_num(get(row, i)) for i in cols.dir_right] if None not in cols.dir_right else nan3
            g = [_tsv_num(get(row, i)) for i in cols.gaze3d] if None not in cols.gaze3d else nan3
        except ValueError as exc:
            c.bad(f"row {ln}", str(exc))
            continue
        for iv, eye in zip(cols.validity, ("l", "r"), strict=True):
            v = get(row, iv).strip().lower()
            invalid = v.startswith("invalid") or (v.isdigit() and int(v) >= 2)
            if invalid and eye == "l":
                p_l, d_l = math.nan, nan3
            elif invalid:
                p_r, d_r = math.nan, nan3
        out.t.append(ts)
        out.pl.append(p_l)
        out.pr.append(p_r)
        out.dl.append(d_l)
        out.dr.append(d_r)
        out.g3.append(g)
        out.fx.append(get(row, cols.movement).strip().lower() == "fixation")
        out.participant = out.participant or get(row, cols.participant)
    return out


def _time_scale(path: Path, unit: str, t: np.ndarray, c: Counter) -> float:
    """Seconds per timestamp unit: from the header's unit, else guessed from the median sample interval."""
    if unit in ("μs", "µs", "us", "microseconds"):
        return 1e-6
    if unit in ("ms", "milliseconds"):
        return 1e-3
    if unit in ("s", "seconds"):
        return 1.0
    d = np.diff(t)
    med = float(np.median(d[d > 0])) if (d > 0).any() else 10.0
    scale = 1e-6 if med > 500 else 1e-3
    c.messages.append(
        f"{path.name}: timestamp unit not given; guessed {'μs' if scale == 1e-6 else 'ms'} "
        f"from the median sample interval"
    )
    return scale


def read_prolab_tsv(path: str | Path, *, recording_name: str | None = None) -> GazeRecording:
    """Read a Tobii Pro Lab data export (tab-separated).

    Args:
        path: the ``.tsv`` file.
        recording_name: which recording of a multi-recording export (``Recording name``).

    Returns:
        The recording, with ``fixation`` from ``Eye movement type`` when that column is present.

    Raises:
        InputError: missing file, no timestamp or pupil columns, several recordings and no name.
    """
    path = Path(path)
    if not path.is_file():
        raise InputError(f"{path}: Pro Lab export not found")
    st = path.stat()
    header, rows = _tsv_rows(str(path.resolve()), st.st_mtime_ns, st.st_size)
    if header is None:
        raise InputError(f"{path}: empty file")
    cols = _columns(path, header)
    names_seen = _recording_names(path, rows, cols.recording, recording_name)
    c = Counter()
    smp = _read_rows(header, rows, cols, recording_name, c)
    if not smp.t:
        raise InputError(
            f"{path}: no eye-tracker samples found" + (f" ({c.examples[0]})" if c.examples else "")
        )
    ta = np.asarray(smp.t, dtype=np.float64)
    ta = ta * _time_scale(path, cols.time_unit, ta, c)
    order = np.argsort(ta, kind="stable")
    ta = ta[order]
    keep = np.concatenate([[True], np.diff(ta) > 0])
    c.out_of_order = int((~keep).sum())
    if c.out_of_order:
        c.messages.append(f"{path.name}: {c.out_of_order} row(s) with a repeated timestamp dropped")
    sel = order[keep]
    pl_a, pr_a = np.asarray(smp.pl)[sel], np.asarray(smp.pr)[sel]
    dl_a, dr_a, g3_a = np.asarray(smp.dl)[sel], np.asarray(smp.dr)[sel], np.asarray(smp.g3)[sel]
    pl_a[pl_a <= 0] = np.nan
    pr_a[pr_a <= 0] = np.nan
    with np.errstate(invalid="ignore", divide="ignore"):
        dl_a = dl_a / np.linalg.norm(dl_a, axis=1, keepdims=True)
        dr_a = dr_a / np.linalg.norm(dr_a, axis=1, keepdims=True)
        comb = g3_a / np.linalg.norm(g3_a, axis=1, keepdims=True)
    empty = ~np.isfinite(pl_a) & ~np.isfinite(pr_a) & ~np.isfinite(dl_a).all(1) & ~np.isfinite(dr_a).all(1)
    rep = c.report(int(keep.sum()), pl_a, pr_a, dl_a, dr_a, empty)  # the samples kept
    for m in rep.messages:
        logger.info("%s", m)
    src = str(path) + (f"#{recording_name}" if recording_name else "")
    return GazeRecording(
        t_s=ta[keep],
        pupil_left_mm=pl_a,
        pupil_right_mm=pr_a,
        gaze_dir_left=dl_a,
        gaze_dir_right=dr_a,
        gaze_dir_combined=comb if np.isfinite(comb).all(axis=1).any() else None,
        fixation=np.asarray(smp.fx, dtype=bool)[sel] if cols.movement is not None else None,
        source=src,
        format="prolab_tsv",
        events=tuple(sorted(smp.events, key=lambda e: e.t_s)),
        report=rep,
        meta={"participant": smp.participant, "recording_name": recording_name or next(iter(names_seen), "")},
    )


def write_prolab_tsv(
    path: str | Path,
    recs: Sequence[tuple[str, GazeRecording]],
    *,
    time_unit: str = "μs",
    decimal_comma: bool = False,
    participant: str = "P1",
) -> Path:
    """Write recordings as a Tobii Pro Lab-style data export (tests, examples, conversions).

    Columns: Recording timestamp [unit], Sensor, Participant name, Recording name, Gaze direction
    left/right X/Y/Z, Pupil diameter left/right [mm], Validity left/right, Eye movement type
    (when the recording has ``fixation``).

    Args:
        path: output file.
        recs: (recording name, recording) pairs, written one after the other.
        time_unit: ``μs`` or ``ms``.
        decimal_comma: write decimal commas (as Pro Lab does in some locales).
        participant: participant name.
    """
    path = Path(path)
    scale = 1e6 if time_unit in ("μs", "us") else 1e3
    has_fix = any(r.fixation is not None for _, r in recs)
    cols = [f"Recording timestamp [{time_unit}]", "Sensor", "Participant name", "Recording name"]
    cols += [f"Gaze direction {e} {a}" for e in ("left", "right") for a in "XYZ"]
    cols += ["Pupil diameter left [mm]", "Pupil diameter right [mm]", "Validity left", "Validity right"]
    if has_fix:
        cols.append("Eye movement type")

    def f(v: float, nd: int = 6) -> str:
        if not math.isfinite(v):
            return ""
        txt = f"{v:.{nd}f}"
        return txt.replace(".", ",") if decimal_comma else txt

    out = ["\t".join(cols)]
    for name, r in recs:
        for i in range(len(r)):
            vl = np.isfinite(r.pupil_left_mm[i]) or np.isfinite(r.gaze_dir_left[i]).all()
            vr = np.isfinite(r.pupil_right_mm[i]) or np.isfinite(r.gaze_dir_right[i]).all()
            row = [str(int(round(r.t_s[i] * scale))), "Eye Tracker", participant, name]
            row += [f(x) for x in r.gaze_dir_left[i]] + [f(x) for x in r.gaze_dir_right[i]]
            row += [
                f(r.pupil_left_mm[i], 4),
                f(r.pupil_right_mm[i], 4),
                "Valid" if vl else "Invalid",
                "Valid" if vr else "Invalid",
            ]
            if has_fix:
                fx = r.fixation
                row.append(
                    ""
                    if fx is None
                    else ("Fixation" if fx[i] else ("Saccade" if vl or vr else "EyesNotFound"))
                )
            out.append("\t".join(row))
    path.write_text("\n".join(out) + "\n", encoding="utf-8")
    return path
