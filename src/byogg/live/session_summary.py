"""What ``session.json`` holds: a live session summed up from its events (pure; no files, no clock).

:class:`SessionSummary` takes the session's events one by one (:meth:`SessionSummary.add`, cheap enough for
the loop's thread: it keeps numbers, never frames) and gives the summary as a JSON-ready dict
(:meth:`SessionSummary.result`); :func:`summarize_session` is the same over a list of events.

The figures (times in the summary are seconds since the session started, ``SessionStarted.t_s``):

- ``loop_ms``: the loop's time per processed frame, ``processed_s - received_s`` (odometry, selection and
  controller), as ``{p50, p99}``;
- ``capture_to_command_ms``: for each command sent because of a frame, ``CommandSent.t_s - capture_s``;
- ``frames``: ``processed`` (FrameProcessed events), ``dropped`` (the camera's count of frames replaced by a
  newer one before the loop took them: the largest ``dropped_total`` seen) and ``received = processed +
  dropped`` (every frame the camera captured, as far as the loop knows);
- ``safe_states``: every :class:`~byogg.live.events.SafeState` with its reason, detail and reaction time
  ``reaction_ms = t_s - detected_s``;
- ``attempts``: one entry per :class:`~byogg.live.events.AttemptEnded`: trigger frame, status, selected grasp
  index (None when none), grasp frame, number of candidates;
- ``commands``: how many commands of each operation were sent.

Percentiles interpolate linearly between the ordered values (numpy's default): ``p50`` of ``[1, 2, 3, 4, 10]``
is 3 and ``p99`` is ``4 + 0.96 * (10 - 4) = 9.76``; with no value both are None.
"""

from __future__ import annotations

from array import array
from collections.abc import Callable, Iterable
from typing import Any

import numpy as np

from byogg import __version__
from byogg.live.events import (
    AttemptEnded,
    CommandSent,
    FrameProcessed,
    LiveEvent,
    SafeState,
    SessionEnded,
    SessionStarted,
)

__all__ = ["SessionSummary", "percentiles_ms", "recorded_numbers", "summarize_session"]


def percentiles_ms(values_ms: Iterable[float]) -> dict[str, float | None]:
    """``{"p50", "p99"}`` of ``values_ms`` (linear interpolation; None for both when there is no value).

    Example:
        >>> percentiles_ms([1.0, 2.0, 3.0, 4.0, 10.0])
        {'p50': 3.0, 'p99': 9.76}
    """
    v = np.asarray(list(values_ms), dtype=np.float64)
    if not len(v):
        return {"p50": None, "p99": None}
    return {"p50": round(float(np.percentile(v, 50)), 6), "p99": round(float(np.percentile(v, 99)), 6)}


class SessionSummary:
    """Accumulates a session's events into the summary ``session.json`` holds."""

    def __init__(self) -> None:
        self.t0_s: float | None = None
        self.t_last_s: float | None = None
        self.components: dict[str, str] = {}
        self.config: dict[str, Any] = {}
        self.fps: float | None = None
        self.loop_ms = array("d")  # 8 bytes a value: a long session's figures stay small
        self.capture_to_command_ms = array("d")
        self.processed = 0
        self.dropped = 0
        self.commands: dict[str, int] = {}
        self.safe_states: list[dict[str, Any]] = []
        self._attempts: list[dict[str, Any]] = []  # each attempt's entry (the event holds its frames: not kept)
        self.ended = False
        self.loop_summary: dict[str, Any] = {}

    def _rel(self, t_s: float | None) -> float | None:
        return None if t_s is None else t_s - (self.t0_s or 0.0)

    def add(self, event: LiveEvent) -> None:
        """Count one event (any type; those the summary does not use are ignored)."""
        t = getattr(event, "t_s", None)
        if isinstance(event, FrameProcessed):
            t = event.processed_s
        if t is not None:
            self.t_last_s = t if self.t_last_s is None else max(self.t_last_s, t)
        if isinstance(event, SessionStarted):
            self.t0_s = event.t_s
            self.components, self.config, self.fps = dict(event.components), dict(event.config), event.fps
        elif isinstance(event, FrameProcessed):
            self.processed += 1
            self.loop_ms.append(1000.0 * (event.processed_s - event.received_s))
            self.dropped = max(self.dropped, event.dropped_total)
        elif isinstance(event, CommandSent):
            self.commands[event.op] = self.commands.get(event.op, 0) + 1
            if event.capture_s is not None:
                self.capture_to_command_ms.append(1000.0 * (event.t_s - event.capture_s))
        elif isinstance(event, SafeState):
            self.safe_states.append({
                "t_s": self._rel(event.t_s),
                "reason": event.reason,
                "detail": event.detail,
                "detected_s": self._rel(event.detected_s),
                "reaction_ms": None if event.detected_s is None else 1000.0 * (event.t_s - event.detected_s),
            })
        elif isinstance(event, AttemptEnded):
            r = event.result
            self._attempts.append({
                "attempt": event.attempt,
                "t_s": self._rel(event.t_s),
                "status": r.status,
                "trigger_frame": r.trigger_frame,
                "grasp_frame": r.grasp_frame,
                "selected": r.selected,
                "n_grasps": len(r.reference.grasps) if r.reference is not None else 0,
            })
        elif isinstance(event, SessionEnded):
            self.ended = True
            self.loop_summary = dict(event.summary)

    def attempts(self, frame_index: Callable[[int], int | None] | None = None) -> list[dict[str, Any]]:
        """One entry per attempt; ``frame_index`` maps the camera's frame numbers to the recording's (see
        :meth:`result`)."""
        out = [dict(a) for a in self._attempts]
        return out if frame_index is None else recorded_numbers(out, frame_index)

    def result(self, frame_index: Callable[[int], int | None] | None = None) -> dict[str, Any]:
        """The summary as a JSON-ready dict.

        Args:
            frame_index: maps a camera frame number (``RgbFrame.index``) to its number in the recording
                (None for a frame not recorded); the attempts' ``trigger_frame`` and ``grasp_frame`` are then
                the recording's (what ``byogg run`` on the recording reports), with the camera's numbers in
                ``camera_trigger_frame`` and ``camera_grasp_frame``. None: the camera's numbers.
        """
        out: dict[str, Any] = {
            "version": __version__,
            "ended": self.ended,
            "duration_s": None if self.t_last_s is None or self.t0_s is None else self.t_last_s - self.t0_s,
            "fps": self.fps,
            "loop_ms": percentiles_ms(self.loop_ms),
            "capture_to_command_ms": percentiles_ms(self.capture_to_command_ms),
            "frames": {"received": self.processed + self.dropped, "processed": self.processed,
                       "dropped": self.dropped},
            "commands": dict(self.commands),
            "safe_states": list(self.safe_states),
            "attempts": self.attempts(frame_index),
            "components": dict(self.components),
            "config": dict(self.config),
        }
        for key, value in self.loop_summary.items():  # the loop's own figures, where they add to these
            out.setdefault(key, value)
        return out


def recorded_numbers(attempts: Iterable[dict[str, Any]], frame_index: Callable[[int], int | None]) -> list[dict]:
    """The summary's attempt entries (camera frame numbers) with ``trigger_frame`` and ``grasp_frame`` in a
    recording's numbers (``frame_index``: camera number -> recorded number, None for a frame not recorded) and
    the camera's in ``camera_trigger_frame`` and ``camera_grasp_frame``. The recorder applies it to the summary
    the session ended with."""
    out = []
    for a in attempts:
        entry = dict(a)
        for key in ("trigger_frame", "grasp_frame"):
            entry[f"camera_{key}"] = camera = a[key]
            entry[key] = None if camera is None else frame_index(camera)
        out.append(entry)
    return out


def summarize_session(
    events: Iterable[LiveEvent], *, frame_index: Callable[[int], int | None] | None = None
) -> dict[str, Any]:
    """The summary of a session's events (what ``session.json`` holds); see :meth:`SessionSummary.result`."""
    s = SessionSummary()
    for e in events:
        s.add(e)
    return s.result(frame_index)
