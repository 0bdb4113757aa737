"""Record a live session (``byogg live --record DIR``): a background writer behind a :class:`SessionObserver`.

```
DIR/
  rgb/000000.png ...   every frame the loop processed, in order (PNG, lossless); frames the camera dropped
                       never reached the loop and are not recorded
  depth/000000.png ... when the camera has depth: uint16 mm, one per frame (0 = no value)
  intrinsics.txt       "fx fy cx cy" and "width height", every digit (a replay sees the same camera)
  emg.csv              every EMG sample, "t_s,open,close", every digit (a time equal to the previous one is
                       written 1 ulp after it, one older is left out as the loop leaves it out; counted)
  meta.json            {"fps", "n_frames", "timestamps": [one per frame], "t0_s", "source": "byogg live", ...}
  config.toml          the session's complete configuration (SessionStarted.config)
  log.jsonl            one JSON object a line: frame timings, transitions, references, commands, attempts,
                       safe states ("kind" says which)
  attempts/001/ ...    each attempt's run outputs (the contract of ``byogg run``) and its config.toml
  session.json         on close: the summary the session ended with (SessionEnded: byogg.live.session_summary),
                       its attempts in the recording's frame numbers, and the recording's own figures
```

DIR holds a sequence in the input contract: ``byogg run DIR`` replays it with the real capture times
(meta.json ``timestamps``) and the recorded EMG. Every time in the recording (timestamps, emg.csv, log,
session.json) is in seconds since the session started (``SessionStarted.t_s``, which meta.json keeps as
``t0_s``). Frames are numbered in the recording's order; the attempts' outputs use these numbers (the
camera's own are in ``log.jsonl`` and ``session.json``), so ``byogg run DIR --config
DIR/attempts/001/config.toml`` (the session's pipeline, controller and trigger detector, started at the
attempt's trigger frame) replays that attempt, and with ``[trigger] source = "emg"`` ``byogg run DIR``
replays the first attempt from the recorded EMG. (An attempt with a frame that was not recorded, or a
camera whose counter went back so that its numbers name no single frame, keeps the camera's numbers and
gets no config.toml: ``frame_numbering`` in ``log.jsonl`` and ``session.json`` says which.)

:meth:`SessionRecorder.handle` never blocks the loop: it queues the event for the writer thread (which encodes and writes). The queue is bounded:

- frames: at most ``max_pending_frames`` wait to be written. A frame that finds them all waiting is not
  recorded (its timings still are, in ``log.jsonl``, with ``"recorded": null``); it is counted in
  ``session.json`` (``recording.frames_not_recorded``, ``recording.complete`` false) and logged, and the
  recording goes on. That is the only data a slow disk can cost;
- everything else (EMG samples, log records, attempts) is small and is never dropped; when
  ``max_pending_records`` of them wait (the disk is stalled), the recording stops with an error.

A failed write (a full disk, an unwritable folder, a stalled writer) stops the recording: :attr:`error`
is set to a one-line message (``"recording: DIR/rgb/000041.png: No space left on device"``), the work
still queued is dropped (counted), and every later :meth:`handle` raises :class:`~byogg.errors.InputError`
with it. The loop (which takes the recorder as a *critical* observer) then puts the hand in the safe state
with reason ``recording_error`` and ends the session: control does not go on unrecorded once a recording
was asked for (a lab's trial whose data is not being kept is not a trial). What was written stays: every
file is either written whole (rgb/, depth/, intrinsics.txt, meta.json, config.toml, session.json and each
attempt's folder are written to a temporary name and renamed) or cut back to its last whole line (emg.csv
and log.jsonl are appended to, and a failed append is truncated). meta.json is rewritten every
``checkpoint_s`` of session time, after each attempt and safe state, and on close, so after a crash it
indexes every frame up to its last checkpoint.
"""

from __future__ import annotations

import collections
import copy
import dataclasses
import json
import logging
import os
import threading
from collections.abc import Mapping
from pathlib import Path
from typing import Any, BinaryIO

import cv2
import numpy as np
from numpy.typing import NDArray

from byogg import __version__
from byogg.errors import ByoggError, ConfigError, InputError, UnknownComponentError
from byogg.io.atomic import atomic_path
from byogg.io.images import depth_to_mm_u16
from byogg.io.outputs import check_out_dir, to_jsonable
from byogg.io.toml import toml_text
from byogg.live.events import (
    AttemptEnded,
    CommandSent,
    EmgReceived,
    FrameProcessed,
    LiveEvent,
    ReferenceReady,
    SafeState,
    SessionEnded,
    SessionStarted,
    Transition,
)
from byogg.live.session_summary import recorded_numbers
from byogg.run.config import run_config_from_dict, run_config_table
from byogg.run.outputs import write_run
from byogg.run.result import RunResult
from byogg.types import RgbFrame
from byogg.validate import check_int, check_positive

__all__ = ["SessionRecorder"]

logger = logging.getLogger(__name__)

_RUN_TABLES = ("pipeline", "controller", "trigger")
_CONFIG_HEADER = """byogg live session configuration, complete (SessionStarted.config).
The attempts' replays: byogg run DIR --config DIR/attempts/NNN/config.toml --out OUT"""


def _write_some(f: BinaryIO, data: memoryview) -> int:
    """Write part or all of ``data`` to the unbuffered file ``f``; the bytes written (every write of the
    recorder goes through here)."""
    n = f.write(data)
    return len(data) if n is None else n


def _write_all(f: BinaryIO, data: bytes) -> None:
    view = memoryview(data)
    while view:
        view = view[_write_some(f, view):]


def _write_file(path: Path, data: bytes) -> None:
    """Write ``data`` to ``path`` whole or not at all (a temporary sibling renamed when complete)."""
    with atomic_path(path, keep_suffix=True) as tmp, open(tmp, "wb", buffering=0) as f:
        _write_all(f, data)


class _AppendFile:
    """A file written by appending whole records; a failed append is cut back to the last whole record."""

    def __init__(self, path: Path, header: bytes = b"") -> None:
        self.path = path
        self._f: BinaryIO = open(path, "xb", buffering=0)  # noqa: SIM115 (closed in close())
        self._size = 0
        if header:
            self.append(header)

    def append(self, data: bytes) -> None:
        try:
            _write_all(self._f, data)
        except OSError:
            self._f.truncate(self._size)
            raise
        self._size += len(data)

    def close(self) -> None:
        self._f.close()


def _png(image: NDArray[Any], where: Path, level: int) -> bytes:
    ok, buf = cv2.imencode(".png", image, [cv2.IMWRITE_PNG_COMPRESSION, level])
    if not ok:
        raise InputError(f"{where}: could not encode the PNG")
    return buf.tobytes()


def _intrinsics_text(K_px: NDArray[np.float64], size_wh: tuple[int, int]) -> str:
    """intrinsics.txt with every digit (repr), so the replay's camera is the session's, bit for bit."""
    fx, fy, cx, cy = (float(K_px[0, 0]), float(K_px[1, 1]), float(K_px[0, 2]), float(K_px[1, 2]))
    return f"{fx!r} {fy!r} {cx!r} {cy!r}\n{int(size_wh[0])} {int(size_wh[1])}\n"


def _json_line(record: Mapping[str, Any]) -> bytes:
    return (json.dumps(to_jsonable(record), separators=(",", ":")) + "\n").encode()


def _os_message(exc: OSError) -> str:
    where = f"{exc.filename}: " if exc.filename else ""
    return f"{where}{exc.strerror or exc}"


def _renumbered(res: RunResult, index: Mapping[int, int], t0_s: float) -> RunResult | None:
    """``res`` with its frames numbered as in the recording and its times since the session's start; None
    when one of its frames is not in the recording."""
    ref, first = res.reference, res.first_frame
    used = [res.trigger_frame, res.grasp_frame, *(p.index for p in res.poses),
            ref.frame.index if ref is not None else None, first.index if first is not None else None]
    if any(i is not None and i not in index for i in used):
        return None

    def frame(f: RgbFrame) -> RgbFrame:
        return dataclasses.replace(f, index=index[f.index], timestamp_s=f.timestamp_s - t0_s)

    return dataclasses.replace(
        res,
        trigger_frame=None if res.trigger_frame is None else index[res.trigger_frame],
        grasp_frame=None if res.grasp_frame is None else index[res.grasp_frame],
        poses=[dataclasses.replace(p, index=index[p.index], timestamp_s=p.timestamp_s - t0_s) for p in res.poses],
        reference=None if ref is None else dataclasses.replace(ref, frame=frame(ref.frame)),
        first_frame=None if first is None else frame(first),
        hand_log=[{**r, "t_s": r["t_s"] - t0_s} if "t_s" in r else r for r in res.hand_log],
        transitions=[{**r, "t_s": r["t_s"] - t0_s} if "t_s" in r else r for r in res.transitions],
    )


class SessionRecorder:
    """Writes a live session to ``out_dir`` (the layout and the failure rules: the module docstring).

    Args:
        out_dir: the recording's folder; absent or empty (a recording never overwrites another).
        max_pending_frames: frames that may wait for the writer; a frame beyond them is not recorded (counted).
        max_pending_records: other work items that may wait; beyond them the recording stops with an error.
        checkpoint_s: meta.json is rewritten after this much session time (and after attempts, safe states
            and on close).
        close_timeout_s: :meth:`close` waits this long for the writer to finish the queued work.
        png_compression: zlib level of the PNGs, 0-9 (lossless at every level). At 640x480 with sensor noise,
            level 1 encodes a colour frame in about 16 ms (580 kB) and a depth frame in 8 ms (210 kB); level 0
            in 7 and 4 ms, at 920 and 610 kB.

    Raises:
        InputError: ``out_dir`` is a file, not empty, or cannot be created or written.

    Example:
        >>> # rec = SessionRecorder("R"); loop observers: [rec]; ...; rec.close()
        >>> # if rec.error: the loop goes to the safe state with reason "recording_error"
    """

    def __init__(
        self,
        out_dir: str | Path,
        *,
        max_pending_frames: int = 120,
        max_pending_records: int = 100_000,
        checkpoint_s: float = 5.0,
        close_timeout_s: float = 60.0,
        png_compression: int = 1,
    ) -> None:
        check_int("png_compression", png_compression, min_value=0, max_value=9)
        check_int("max_pending_frames", max_pending_frames, min_value=1)
        check_int("max_pending_records", max_pending_records, min_value=1)
        check_positive("checkpoint_s", checkpoint_s, allow_zero=True)
        check_positive("close_timeout_s", close_timeout_s)
        self.root = check_out_dir(out_dir, what="--record")
        if self.root.is_dir() and any(self.root.iterdir()):
            raise InputError(f"--record {self.root}: expected an absent or empty folder, it holds files "
                             "(a recording never overwrites another)")
        try:
            self.root.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise InputError(f"--record {self.root}: cannot create it ({exc.strerror})") from None
        if not os.access(self.root, os.W_OK | os.X_OK):
            raise InputError(f"--record {self.root}: the folder is not writable")
        self.max_pending_frames = int(max_pending_frames)
        self.max_pending_records = int(max_pending_records)
        self.checkpoint_s = float(checkpoint_s)
        self.close_timeout_s = float(close_timeout_s)
        self.png_compression = int(png_compression)
        self._final_summary: dict[str, Any] | None = None  # the session's summary, from SessionEnded
        self._cv = threading.Condition()
        self._queue: collections.deque[tuple[Any, ...]] = collections.deque()
        self._pending_frames = 0
        self._error: str | None = None
        self._closed = False
        self._t0_s: float | None = None
        self._index: dict[int, int] = {}  # camera frame number -> recording frame number
        self._numbering_ambiguous = False
        self._n_accepted = 0
        self.frames_not_recorded = 0
        self.work_not_written = 0
        # the writer thread's state
        self._started: SessionStarted | None = None
        self._timestamps: list[float] = []
        self._has_depth: bool | None = None
        self._log: _AppendFile | None = None
        self._emg: _AppendFile | None = None
        self._last_checkpoint_s = 0.0
        self._emg_last_t_s: float | None = None
        self.emg_times_adjusted = 0
        self.emg_samples_out_of_order = 0
        self._attempt_outputs: dict[int, str | None] = {}
        self._finished = False
        self._bug = False
        self._thread = threading.Thread(target=self._run, name="byogg-recorder", daemon=True)
        self._thread.start()

    # -- the loop's side -----------------------------------------------------------------------------

    @property
    def error(self) -> str | None:
        """The one-line reason the recording stopped (None while it records)."""
        return self._error

    @property
    def frames_recorded(self) -> int:
        """Frames accepted for the recording so far (written or waiting to be)."""
        return self._n_accepted

    def handle(self, event: LiveEvent) -> None:
        """Queue ``event``'s work for the writer (never blocks).

        Raises:
            InputError: the recording stopped (:attr:`error`), the recorder is closed, or the first event was
                not :class:`SessionStarted`.
        """
        with self._cv:
            if self._error is not None:
                raise InputError(self._error)
            if self._closed:
                raise InputError("recording: the recorder is closed")
            if self._t0_s is None and not isinstance(event, SessionStarted):
                raise InputError(f"recording: expected SessionStarted first, got {type(event).__name__}")
            if isinstance(event, SessionStarted):
                self._t0_s = event.t_s
            elif isinstance(event, SessionEnded):
                self._final_summary = dict(event.summary)
            if isinstance(event, FrameProcessed):
                self._queue_frame(event)
            elif not isinstance(event, EmgReceived) or event.samples:
                self._queue_record(("event", event))
            self._cv.notify()

    def _queue_frame(self, event: FrameProcessed) -> None:
        if self._pending_frames >= self.max_pending_frames:
            self.frames_not_recorded += 1
            if self.frames_not_recorded == 1 or self.frames_not_recorded % 100 == 0:
                logger.warning("recording: the writer is behind, %d frame(s) not recorded so far",
                               self.frames_not_recorded)
            self._queue_record(("record", self._frame_record(None, event)))  # not the frame: its record
            return
        k = self._n_accepted
        self._n_accepted += 1
        if event.frame.index in self._index and not self._numbering_ambiguous:
            self._numbering_ambiguous = True  # the camera's counter went back: its numbers name no frame
            logger.warning("recording: camera frame number %d came twice; the attempts keep the camera's numbers",
                           event.frame.index)
        self._index[event.frame.index] = k
        self._pending_frames += 1
        self._queue.append(("frame", k, event))

    def _queue_record(self, item: tuple[Any, ...]) -> None:
        if len(self._queue) - self._pending_frames >= self.max_pending_records:
            self._fail_locked(f"recording: the writer fell {self.max_pending_records} records behind "
                              "(the disk is too slow or stalled)")
            raise InputError(self._error)
        self._queue.append(item)

    def close(self) -> None:
        """Write what is queued, meta.json and session.json; stop the writer (idempotent).

        The recording's own failure is not raised here (it is :attr:`error`, and in session.json).
        """
        with self._cv:
            if self._closed:
                return
            self._closed = True
            self._queue.append(("close",))
            self._cv.notify()
        self._thread.join(self.close_timeout_s)
        if self._thread.is_alive():
            with self._cv:
                self._fail_locked(f"recording: the writer did not finish within {self.close_timeout_s:g} s")
        if not self._finished and not self._thread.is_alive() and not self._bug:  # keep what still can be
            try:
                self._write_meta()
                self._write_session_json()
            except (OSError, ByoggError) as exc:
                logger.error("recording: %s: session.json not written (%s)", self.root,
                             _os_message(exc) if isinstance(exc, OSError) else exc)

    def __enter__(self) -> SessionRecorder:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def _fail_locked(self, message: str) -> None:
        if self._error is None:
            self._error = message
            logger.error("%s", message)
        lost = [it for it in self._queue if it[0] != "close"]
        self.work_not_written += len(lost)
        self._queue = collections.deque(it for it in self._queue if it[0] == "close")
        self._pending_frames = 0

    # -- the writer thread ---------------------------------------------------------------------------

    def _run(self) -> None:
        try:
            while True:
                with self._cv:
                    while not self._queue:
                        self._cv.wait()
                    item = self._queue.popleft()
                if item[0] == "close":
                    self._finish()
                    return
                self._do(item)
        except (OSError, ByoggError) as exc:
            with self._cv:
                self._fail_locked("recording: " + (_os_message(exc) if isinstance(exc, OSError) else str(exc)))
        except BaseException as exc:  # a bug: the recording stops (the loop is told), and it is raised
            self._bug = True
            with self._cv:
                self._fail_locked(f"recording: internal error ({type(exc).__name__}: {exc})")
            raise
        finally:
            for f in (self._log, self._emg):
                if f is not None:
                    f.close()

    def _do(self, item: tuple[Any, ...]) -> None:
        if item[0] == "record":
            self._append_log(item[1])
            return
        if item[0] == "frame":
            _, k, event = item
            self._write_frame(k, event.frame)
            with self._cv:
                self._pending_frames = max(self._pending_frames - 1, 0)
            self._append_log(self._frame_record(k, event))
            if event.processed_s - self._last_checkpoint_s >= self.checkpoint_s:
                self._write_meta()
                self._last_checkpoint_s = event.processed_s
            return
        event = item[1]
        if isinstance(event, SessionStarted):
            self._start(event)
        elif isinstance(event, EmgReceived):
            self._write_emg(event)
        elif isinstance(event, AttemptEnded):
            self._write_meta()  # the attempt's frames are indexed before its outputs refer to them
            self._write_attempt(event)
        else:
            self._append_log(self._record(event))
            if isinstance(event, SafeState):
                self._write_meta()

    def _write_emg(self, ev: EmgReceived) -> None:
        """Append the samples (every digit). emg.csv's times must increase: a sample older than the previous
        one is not written (the loop gives the controller no such sample either), one at the same time is
        written 1 ulp after it; both are counted."""
        assert self._emg is not None
        t0, rows = self._t0(), []
        for s in ev.samples:
            t = float(s.t_s) - t0
            if self._emg_last_t_s is not None and t < self._emg_last_t_s:
                self.emg_samples_out_of_order += 1
                continue
            if self._emg_last_t_s is not None and t == self._emg_last_t_s:
                t = float(np.nextafter(self._emg_last_t_s, np.inf))
                self.emg_times_adjusted += 1
            self._emg_last_t_s = t
            rows.append(f"{t!r},{float(s.open)!r},{float(s.close)!r}\n")
        self._emg.append("".join(rows).encode())

    def _t0(self) -> float:
        assert self._started is not None
        return self._started.t_s

    def _start(self, ev: SessionStarted) -> None:
        self._started = ev
        self._last_checkpoint_s = ev.t_s
        (self.root / "rgb").mkdir(exist_ok=True)
        _write_file(self.root / "intrinsics.txt", _intrinsics_text(np.asarray(ev.intrinsics_K_px), ev.size_wh).encode())
        _write_file(self.root / "config.toml", toml_text(ev.config, header=_CONFIG_HEADER).encode())
        self._emg = _AppendFile(self.root / "emg.csv", b"t_s,open,close\n")
        self._log = _AppendFile(self.root / "log.jsonl")
        self._append_log(self._record(ev))
        self._write_meta()

    def _write_frame(self, k: int, frame: RgbFrame) -> None:
        name = f"{k:06d}.png"
        path = self.root / "rgb" / name
        _write_file(path, _png(cv2.cvtColor(frame.image_rgb_u8, cv2.COLOR_RGB2BGR), path, self.png_compression))
        if self._has_depth is None:
            self._has_depth = frame.depth_sensor_m is not None
            if self._has_depth:
                (self.root / "depth").mkdir(exist_ok=True)
        if self._has_depth:
            depth = frame.depth_sensor_m
            h, w = frame.image_rgb_u8.shape[:2]
            mm = depth_to_mm_u16(depth) if depth is not None else np.zeros((h, w), np.uint16)  # one per frame
            dpath = self.root / "depth" / name
            _write_file(dpath, _png(mm, dpath, self.png_compression))
        self._timestamps.append(frame.timestamp_s - self._t0())

    def _append_log(self, record: Mapping[str, Any]) -> None:
        assert self._log is not None
        self._log.append(_json_line(record))

    def _write_meta(self) -> None:
        ev = self._started
        if ev is None:
            return
        meta = {
            "fps": float(ev.fps),
            "n_frames": len(self._timestamps),
            "timestamps": list(self._timestamps),
            "t0_s": ev.t_s,
            "size_wh": list(ev.size_wh),
            "source": "byogg live",
            "components": dict(ev.components),
        }
        _write_file(self.root / "meta.json", (json.dumps(to_jsonable(meta), indent=1) + "\n").encode())

    def _attempt_table(self, trigger_frame: int, t_s: float) -> dict[str, Any] | None:
        """The run configuration that replays an attempt: the session's pipeline, controller and trigger
        detector, started at frame ``trigger_frame`` of the recording; None when the session's config has none."""
        assert self._started is not None
        base = {k: copy.deepcopy(v) for k, v in self._started.config.items() if k in _RUN_TABLES}
        base["trigger"] = {**base.get("trigger", {}), "source": "frame", "frame": int(trigger_frame)}
        try:
            return run_config_table(run_config_from_dict(base))
        except (ConfigError, UnknownComponentError) as exc:  # the outputs are still written, without it
            self._append_log({"kind": "recorder", "t_s": t_s, "what": "attempt_config", "detail": str(exc)})
            return None

    def _write_attempt(self, ev: AttemptEnded) -> None:
        res = ev.result
        if res.first_frame is None and ev.frames:
            res = dataclasses.replace(res, first_frame=ev.frames[0])
        renumbered = None if self._numbering_ambiguous else _renumbered(res, self._index, self._t0())
        rel = f"attempts/{ev.attempt:03d}"
        outputs: str | None = rel
        if res.reference is None and res.first_frame is None:
            outputs = None  # nothing to draw the outputs from
        else:
            out = renumbered or res
            table = (self._attempt_table(out.trigger_frame, ev.t_s - self._t0())
                     if renumbered is not None and out.trigger_frame is not None else None)
            (self.root / "attempts").mkdir(exist_ok=True)
            write_run(self.root / rel, out, sequence=str(self.root), config=table)
        self._attempt_outputs[ev.attempt] = outputs
        self._append_log({
            "kind": "attempt", "t_s": ev.t_s - self._t0(), "attempt": ev.attempt, "status": res.status,
            "trigger_frame": renumbered.trigger_frame if renumbered is not None else None,
            "camera_trigger_frame": res.trigger_frame, "selected": res.selected, "outputs": outputs,
            "frame_numbering": "recording" if renumbered is not None else "camera",
        })

    def _frame_record(self, k: int | None, ev: FrameProcessed) -> dict[str, Any]:
        t0 = self._t0_s or 0.0  # set on the loop's thread: this record is made on either thread
        return {
            "kind": "frame", "t_s": ev.processed_s - t0, "index": ev.frame.index, "recorded": k,
            "capture_s": ev.frame.timestamp_s - t0, "received_s": ev.received_s - t0,
            "loop_ms": 1000.0 * (ev.processed_s - ev.received_s), "state": ev.state.value,
            "attempt": ev.attempt, "tracking_ok": ev.tracking_ok, "candidate": ev.candidate,
            "distance_m": ev.distance_m, "dropped_total": ev.dropped_total,
        }

    def _record(self, ev: LiveEvent) -> dict[str, Any]:
        """The log record of an event (times since the session's start)."""
        t0 = self._t0()
        if isinstance(ev, SessionStarted):
            return {"kind": "session_started", "t_s": 0.0, "t0_s": ev.t_s, "components": ev.components,
                    "fps": ev.fps, "size_wh": list(ev.size_wh)}
        if isinstance(ev, Transition):
            return {"kind": "transition", "t_s": ev.t_s - t0, "event": ev.event, "from": ev.from_state.value,
                    "to": ev.to_state.value, "actions": list(ev.actions)}
        if isinstance(ev, ReferenceReady):
            ref = ev.reference
            return {"kind": "reference", "t_s": ev.t_s - t0, "attempt": ev.attempt, "frame": ref.frame.index,
                    "n_grasps": len(ref.grasps), "searches": ref.searches, "compute_ms": ev.compute_ms}
        if isinstance(ev, CommandSent):
            return {"kind": "command", "t_s": ev.t_s - t0, "op": ev.op,
                    "command": ev.command.as_dict() if ev.command is not None else None,
                    "fingers_cmd": ev.fingers_cmd, "thumb": ev.thumb,
                    "capture_s": None if ev.capture_s is None else ev.capture_s - t0,
                    "latency_ms": None if ev.capture_s is None else 1000.0 * (ev.t_s - ev.capture_s)}
        if isinstance(ev, SafeState):
            return {"kind": "safe_state", "t_s": ev.t_s - t0, "reason": ev.reason, "detail": ev.detail,
                    "detected_s": None if ev.detected_s is None else ev.detected_s - t0}
        if isinstance(ev, SessionEnded):
            return {"kind": "session_ended", "t_s": ev.t_s - t0}
        return {"kind": type(ev).__name__, "t_s": getattr(ev, "t_s", t0) - t0}

    def _finish(self) -> None:
        self._write_meta()
        self._write_session_json()
        self._finished = True

    def _session_summary(self) -> dict[str, Any]:
        """The summary the session ended with (:class:`SessionEnded`, the loop's one
        :class:`~byogg.live.session_summary.SessionSummary`), its attempts in the recording's frame numbers; a
        recording that stopped before the end has none: ``{"ended": False}`` (``log.jsonl`` has the events)."""
        if self._final_summary is None:
            return {"version": __version__, "ended": False}
        summary = dict(self._final_summary)
        if not self._numbering_ambiguous:
            summary["attempts"] = recorded_numbers(summary.get("attempts", []), self._index.get)
        return summary

    def _write_session_json(self) -> None:
        if self._started is None:
            return
        with self._cv:
            summary = self._session_summary()
            recording = {
                "frames_recorded": self._n_accepted,
                "frames_not_recorded": self.frames_not_recorded,
                "work_not_written": self.work_not_written,
                "emg_times_adjusted": self.emg_times_adjusted,
                "emg_samples_out_of_order": self.emg_samples_out_of_order,
                "complete": self._error is None and self.frames_not_recorded == 0,
                "error": self._error,
                "t0_s": self._t0(),
                "frame_numbering": "camera" if self._numbering_ambiguous else "recording",
            }
        for entry in summary.get("attempts", []):
            entry["outputs"] = self._attempt_outputs.get(entry["attempt"])
        summary["recording"] = recording
        _write_file(self.root / "session.json", (json.dumps(to_jsonable(summary), indent=1) + "\n").encode())
