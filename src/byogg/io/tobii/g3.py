"""Tobii Pro Glasses 3 recordings: the recording folder, its ``gazedata.gz`` and ``eventdata.gz``.

``gazedata.gz`` is gzip-compressed newline-delimited JSON, one object per sample::

    {"type": "gaze", "timestamp": 12.34, "data": {"gaze2d": [x, y], "gaze3d": [x, y, z],
     "eyeleft": {"gazeorigin": [..], "gazedirection": [..], "pupildiameter": 3.1},
     "eyeright": {...}}}

``timestamp`` is seconds since the recording started. A blink or lost tracking is an empty
``"data": {}``; a missing eye is an empty ``"eyeleft": {}``. The gaze directions are unit
vectors in the scene-camera coordinate system; ``gaze3d`` is the binocular gaze point in
millimetres. ``eventdata.gz`` (same layout) holds API events (``recorder!send-event``) and
sync-port events.
"""

from __future__ import annotations

import dataclasses
import gzip
import json
import logging
import math
import zlib
from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from byogg.cogload.recording import GazeEvent, GazeRecording
from byogg.errors import InputError
from byogg.io.tobii._tally import Counter

__all__ = ["read_g3_events", "read_g3_gazedata", "read_g3_recording", "write_g3_recording"]

logger = logging.getLogger(__name__)


def _lines(path: Path, c: Counter) -> Iterator[tuple[int, bytes]]:
    """Lines of a (possibly gzip-compressed) file; a truncated or damaged stream stops the iteration."""
    with open(path, "rb") as fh:
        magic = fh.read(2)
    opener = gzip.open if magic == b"\x1f\x8b" else open
    i = 0
    try:
        with opener(path, "rb") as fh:  # type: ignore[operator]
            for i, line in enumerate(fh, 1):
                yield i, line
    except (EOFError, zlib.error, gzip.BadGzipFile, OSError) as exc:
        c.truncated = True
        c.messages.append(
            f"{path.name}: the file is truncated or damaged after line {i} ({exc}); "
            f"the {i} line(s) before were kept"
        )


def _vec(v: Any, n: int) -> NDArray[np.float64] | None:
    if v is None:
        return None
    if not isinstance(v, (list, tuple)) or len(v) != n or not all(isinstance(x, (int, float)) for x in v):
        raise ValueError(f"expected {n} numbers, got {v!r}")
    return np.asarray(v, dtype=np.float64)


def _num(v: Any) -> float:
    if v is None:
        return math.nan
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        raise ValueError(f"expected a number, got {v!r}")
    return float(v)


def _eye(d: Any, name: str) -> tuple[float, NDArray[np.float64] | None]:
    if d is None or d == {}:
        return math.nan, None
    if not isinstance(d, dict):
        raise ValueError(f"{name}: expected an object, got {type(d).__name__}")
    try:
        p = _num(d.get("pupildiameter"))
    except ValueError as exc:
        raise ValueError(f"{name}.pupildiameter: {exc}") from None
    try:
        g = _vec(d.get("gazedirection"), 3)
    except ValueError as exc:
        raise ValueError(f"{name}.gazedirection: {exc}") from None
    return p, g


def _gaze_sample(
    obj: dict[str, Any],
) -> tuple[
    float, float, NDArray[np.float64] | None, float, NDArray[np.float64] | None, NDArray[np.float64] | None
]:
    """(t_s, left pupil, left direction, right pupil, right direction, gaze3d) of a gaze object; ValueError if bad."""
    ts = _num(obj.get("timestamp"))
    if not math.isfinite(ts):
        raise ValueError("no timestamp")
    data = obj.get("data", {})
    if data is None:
        data = {}
    if not isinstance(data, dict):
        raise ValueError("data: expected an object")
    p_l, d_l = _eye(data.get("eyeleft"), "eyeleft")
    p_r, d_r = _eye(data.get("eyeright"), "eyeright")
    return ts, p_l, d_l, p_r, d_r, _vec(data.get("gaze3d"), 3)


def _read_samples(
    path: Path, c: Counter
) -> tuple[list[float], list[float], list[float], list[Any], list[Any], list[Any]]:
    """The gaze samples of a gaze data file in order (t, pupil left/right, direction left/right, gaze3d).

    Corrupt lines, other record types and samples whose time is not after the previous one are
    counted in ``c``.
    """
    t, pl, pr, dl, dr, g3 = [], [], [], [], [], []
    nan3 = np.full(3, np.nan)
    last_t = -math.inf
    for i, raw in _lines(path, c):
        if not raw.strip():
            continue
        c.records += 1
        try:
            obj = json.loads(raw)
        except (ValueError, UnicodeDecodeError) as exc:
            c.bad(f"line {i}", f"not valid JSON ({str(exc).splitlines()[0][:60]})")
            continue
        if not isinstance(obj, dict):
            c.bad(f"line {i}", "not a JSON object")
            continue
        if obj.get("type", "gaze") != "gaze":
            c.other += 1
            continue
        try:
            ts, p_l, d_l, p_r, d_r, gz = _gaze_sample(obj)
        except ValueError as exc:
            c.bad(f"line {i}", str(exc))
            continue
        if ts <= last_t:
            c.out_of_order += 1
            continue
        last_t = ts
        t.append(ts)
        pl.append(p_l)
        pr.append(p_r)
        dl.append(nan3 if d_l is None else d_l)
        dr.append(nan3 if d_r is None else d_r)
        g3.append(nan3 if gz is None else gz)
    if c.out_of_order:
        c.messages.append(
            f"{path.name}: {c.out_of_order} sample(s) with a timestamp not after the previous one dropped"
        )
    return t, pl, pr, dl, dr, g3


def read_g3_gazedata(
    path: str | Path,
    *,
    source: str | None = None,
    meta: dict[str, Any] | None = None,
    events: Sequence[GazeEvent] = (),
) -> GazeRecording:
    """Read a Glasses 3 ``gazedata.gz`` (gzip or plain newline-delimited JSON).

    Args:
        path: the gaze data file.
        source: name for messages and outputs (default: the path).
        meta: extra metadata to keep (e.g. from ``recording.g3``).
        events: events to attach.

    Returns:
        The recording; skipped lines are counted in ``report``.

    Raises:
        InputError: the file is missing, or holds no gaze sample at all.
    """
    path = Path(path)
    if not path.is_file():
        raise InputError(f"{path}: gaze data file not found")
    c = Counter()
    t, pl, pr, dl, dr, g3 = _read_samples(path, c)
    if not t:
        why = f"; {c.corrupt} corrupt line(s), e.g. {c.examples[0]}" if c.examples else ""
        raise InputError(f"{path}: no gaze samples found{why}")
    pl_a, pr_a = np.asarray(pl), np.asarray(pr)
    dl_a, dr_a, g3_a = np.asarray(dl), np.asarray(dr), np.asarray(g3)
    pl_a[pl_a <= 0] = np.nan
    pr_a[pr_a <= 0] = np.nan
    empty = (
        ~np.isfinite(pl_a)
        & ~np.isfinite(pr_a)
        & ~np.isfinite(dl_a).all(1)
        & ~np.isfinite(dr_a).all(1)
        & ~np.isfinite(g3_a).all(1)
    )
    rep = c.report(len(t), pl_a, pr_a, dl_a, dr_a, empty)
    comb = g3_a if np.isfinite(g3_a).all(axis=1).any() else None
    if comb is not None:
        with np.errstate(invalid="ignore", divide="ignore"):
            comb = comb / np.linalg.norm(comb, axis=1, keepdims=True)
    return GazeRecording(
        t_s=np.asarray(t),
        pupil_left_mm=pl_a,
        pupil_right_mm=pr_a,
        gaze_dir_left=dl_a,
        gaze_dir_right=dr_a,
        gaze_dir_combined=comb,
        source=source or str(path),
        format="g3",
        events=tuple(events),
        report=rep,
        meta=dict(meta or {}),
    )


def read_g3_events(path: str | Path) -> tuple[tuple[GazeEvent, ...], list[str]]:
    """Read a Glasses 3 ``eventdata.gz``: API events (tag, object) and sync-port events.

    Returns:
        (events sorted by time, messages about skipped lines). Sync-port events get the tag
        ``syncport-in`` / ``syncport-out`` and their value as data.
    """
    path = Path(path)
    c = Counter()
    out: list[GazeEvent] = []
    if not path.is_file():
        return (), []
    for i, raw in _lines(path, c):
        if not raw.strip():
            continue
        try:
            obj = json.loads(raw)
            ts = _num(obj.get("timestamp"))
            data = obj.get("data") or {}
            kind = obj.get("type")
            if kind == "event":
                out.append(GazeEvent(ts, str(data.get("tag", "")), data.get("object")))
            elif kind == "syncport":
                out.append(GazeEvent(ts, f"syncport-{data.get('direction', '')}", data.get("value")))
        except (ValueError, AttributeError, UnicodeDecodeError):
            c.bad(f"line {i}", "not a valid event")
    msgs = list(c.messages)
    if c.corrupt:
        msgs.append(f"{path.name}: {c.corrupt} corrupt event line(s) skipped")
    return tuple(sorted(out, key=lambda e: e.t_s)), msgs


def read_g3_recording(folder: str | Path) -> GazeRecording:
    """Read a Tobii Pro Glasses 3 recording folder (``recording.g3``, ``gazedata.gz``, ``eventdata.gz``).

    A missing or unreadable ``recording.g3`` is reported and ``gazedata.gz`` is read anyway.

    Raises:
        InputError: no folder, or no gaze data file in it.
    """
    folder = Path(folder)
    if not folder.is_dir():
        raise InputError(f"{folder}: Glasses 3 recording folder not found")
    msgs: list[str] = []
    meta: dict[str, Any] = {}
    g3 = folder / "recording.g3"
    gaze_name, event_name = "gazedata.gz", "eventdata.gz"
    if g3.is_file():
        try:
            meta = json.loads(g3.read_text(encoding="utf-8"))
            if not isinstance(meta, dict):
                raise ValueError("not a JSON object")
            gaze_name = str((meta.get("gaze") or {}).get("file") or gaze_name)
            event_name = str((meta.get("events") or {}).get("file") or event_name)
        except (ValueError, UnicodeDecodeError, AttributeError) as exc:
            msgs.append(f"{g3}: unreadable ({exc}); reading {gaze_name} without it")
            meta = {}
    else:
        msgs.append(f"{folder}: no recording.g3; reading {gaze_name} without it")
    gaze = folder / gaze_name
    if not gaze.is_file():
        alt = [p for p in (folder / "gazedata.gz", folder / "gazedata") if p.is_file()]
        if not alt:
            raise InputError(f"{folder}: no gaze data file ({gaze_name}) in the recording folder")
        gaze = alt[0]
    events, emsgs = read_g3_events(folder / event_name)
    rec = read_g3_gazedata(gaze, source=str(folder), meta=meta, events=events)
    expected = (meta.get("gaze") or {}).get("samples") if isinstance(meta.get("gaze"), dict) else None
    n_gaze = rec.report.n_samples + rec.report.n_corrupt + rec.report.n_out_of_order
    if isinstance(expected, int) and expected != n_gaze:
        msgs.append(f"{folder}: recording.g3 lists {expected} gaze samples, the gaze file has {n_gaze}")
    if msgs or emsgs:
        rep = dataclasses.replace(rec.report, messages=tuple(msgs) + rec.report.messages + tuple(emsgs))
        rec = dataclasses.replace(rec, report=rep)
    for m in msgs + emsgs:
        logger.info("%s", m)
    return rec


def _eye_json(d: NDArray[np.float64], ok: bool, p: float, okp: bool, ox: float) -> str:
    """The JSON object of one eye: origin and direction when ``ok``, pupil when ``okp``; ``{}`` when neither."""
    parts = []
    if ok:
        parts.append(
            f'"gazeorigin":[{ox:.1f},-10.0,-25.0],"gazedirection":[{d[0]:.6f},{d[1]:.6f},{d[2]:.6f}]'
        )
    if okp:
        parts.append(f'"pupildiameter":{p:.4f}')
    return "{" + ",".join(parts) + "}"


def _gaze_lines(rec: GazeRecording, g3: NDArray[np.float64]) -> list[str]:
    """The ``gazedata`` lines of ``rec`` with binocular gaze points ``g3`` (N, 3) mm (an empty sample as ``"data": {}``)."""
    n = len(rec)
    ok_l, ok_r, ok_g = (
        np.isfinite(rec.gaze_dir_left).all(1),
        np.isfinite(rec.gaze_dir_right).all(1),
        np.isfinite(g3).all(1),
    )
    okp_l, okp_r = np.isfinite(rec.pupil_left_mm), np.isfinite(rec.pupil_right_mm)
    lines = []
    for i in range(n):
        if not (ok_l[i] or ok_r[i] or okp_l[i] or okp_r[i] or ok_g[i]):
            lines.append(f'{{"type":"gaze","timestamp":{rec.t_s[i]:.6f},"data":{{}}}}')
            continue
        parts = []
        if ok_g[i]:
            g = g3[i]
            z = g[2] if g[2] != 0 else 1.0
            parts.append(
                f'"gaze2d":[{0.5 + 0.5 * g[0] / z:.6f},{0.5 + 0.5 * g[1] / z:.6f}],'
                f'"gaze3d":[{g[0]:.3f},{g[1]:.3f},{g[2]:.3f}]'
            )
        parts.append(
            '"eyeleft":' + _eye_json(rec.gaze_dir_left[i], ok_l[i], rec.pupil_left_mm[i], okp_l[i], 30.0)
        )
        parts.append(
            '"eyeright":' + _eye_json(rec.gaze_dir_right[i], ok_r[i], rec.pupil_right_mm[i], okp_r[i], -30.0)
        )
        lines.append(f'{{"type":"gaze","timestamp":{rec.t_s[i]:.6f},"data":{{{",".join(parts)}}}}}')
    return lines


def write_g3_recording(
    folder: str | Path,
    rec: GazeRecording,
    *,
    gaze3d_mm: NDArray[np.float64] | None = None,
    name: str = "synthetic",
    created: str = "2024-01-01T00:00:00Z",
    events: Sequence[GazeEvent] = (),
) -> Path:
    """Write ``rec`` as a Glasses 3 recording folder (``recording.g3``, ``gazedata.gz``, ``eventdata.gz``).

    Samples without any data are written as ``"data": {}`` (Tobii's empty sample), missing eyes
    as ``{}``. Useful for tests, examples and converting other trackers' data.

    Args:
        folder: created if needed.
        rec: the recording.
        gaze3d_mm: (N, 3) optional binocular gaze points, millimetres.
        name: ``recording.g3`` name.
        created: ``recording.g3`` creation time (ISO 8601).
        events: API events to write to ``eventdata.gz``.

    Returns:
        The folder.
    """
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    n = len(rec)
    g3 = (
        gaze3d_mm
        if gaze3d_mm is not None
        else (rec.gaze_dir_combined * 600.0 if rec.gaze_dir_combined is not None else np.full((n, 3), np.nan))
    )
    lines = _gaze_lines(rec, g3)
    with gzip.open(folder / "gazedata.gz", "wt", encoding="utf-8", compresslevel=5) as fh:
        fh.write("\n".join(lines) + "\n")
    with gzip.open(folder / "eventdata.gz", "wt", encoding="utf-8") as fh:
        for e in events:
            fh.write(
                json.dumps({"type": "event", "timestamp": e.t_s, "data": {"tag": e.tag, "object": e.data}})
                + "\n"
            )
    meta = {
        "uuid": "00000000-0000-0000-0000-000000000000",
        "name": name,
        "version": 2,
        "created": created,
        "duration": float(rec.t_s[-1] - rec.t_s[0]) if n else 0.0,
        "gaze": {
            "file": "gazedata.gz",
            "samples": n,
            "valid-samples": int(np.isfinite(rec.pupil_left_mm).sum()),
        },
        "events": {"file": "eventdata.gz"},
        "meta-folder": "meta",
    }
    (folder / "recording.g3").write_text(json.dumps(meta, indent=2), encoding="utf-8")
    return folder
