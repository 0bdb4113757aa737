"""The one-line console status of a live session (on by default; ``[live] status = false`` turns it off).

On a terminal the line is rewritten in place twice a second::

    live 12.3 s | 29.9 fps | APPROACH #3 | loop 7 ms | cmd 41 ms | drop 2 | camera ok | emg ok

(fps over the last second; ``loop``: the latest frame's received-to-processed time; ``cmd``: the latest
capture-to-command latency; ``drop``: frames the camera dropped and approach frames the worker could not take).
Safe states, attempts and the session's end are printed on their own lines as they happen. When the
stream is not a terminal (a log file), the status line is printed every ``every_s * 10`` seconds instead.
"""

from __future__ import annotations

import sys
from collections import deque
from typing import TextIO

from byogg.live.events import (
    AttemptEnded,
    CommandSent,
    EmgReceived,
    FrameProcessed,
    LiveEvent,
    SafeState,
    SessionEnded,
    SessionStarted,
)
from byogg.types import ControllerState
from byogg.validate import check_positive

__all__ = ["StatusLine"]


class StatusLine:
    """A :class:`~byogg.live.events.SessionObserver` printing the session's state on one line.

    Args:
        stream: where to print (default ``sys.stderr``).
        every_s: how often the line is rewritten on a terminal, in session seconds.
        tty: whether ``stream`` is a terminal (default: ``stream.isatty()``).
    """

    def __init__(self, stream: TextIO | None = None, *, every_s: float = 0.5, tty: bool | None = None) -> None:
        check_positive("status every_s", every_s)
        self.stream = stream or sys.stderr
        self.tty = bool(self.stream.isatty()) if tty is None else tty
        self.every_s = every_s if self.tty else 10.0 * every_s
        self.t0_s = 0.0
        self._last_print_s = -1e9
        self._frame_times: deque[float] = deque()
        self._state = ControllerState.IDLE
        self._attempt: int | None = None
        self._loop_ms: float | None = None
        self._cmd_ms: float | None = None
        self._dropped = 0
        self._faults: set[str] = set()
        self._width = 0

    def handle(self, event: LiveEvent) -> None:
        if isinstance(event, SessionStarted):
            self.t0_s = event.t_s
            names = ", ".join(f"{k}={v}" for k, v in event.components.items())
            self._line(f"live: started ({names})")
        elif isinstance(event, FrameProcessed):
            self._frame(event)
        elif isinstance(event, EmgReceived):
            self._faults.discard("emg_lost")
        elif isinstance(event, CommandSent) and event.capture_s is not None:
            self._cmd_ms = 1e3 * (event.t_s - event.capture_s)
        elif isinstance(event, SafeState):
            self._fault(event)
        elif isinstance(event, AttemptEnded):
            r = event.result
            sel = f", grasp #{r.selected}" if r.selected is not None else ""
            self._line(f"live: attempt {event.attempt} {r.status} (trigger frame {r.trigger_frame}{sel})")
        elif isinstance(event, SessionEnded):
            end = event.summary.get("end", {})
            self._line(f"live: ended ({end.get('reason', 'stopped')}: {end.get('detail', '')})")

    def close(self) -> None:
        if self.tty and self._width:
            self.stream.write("\n")
            self._width = 0
        self.stream.flush()

    # -- internals -------------------------------------------------------------------------------
    def _frame(self, e: FrameProcessed) -> None:
        t = e.processed_s
        self._frame_times.append(e.frame.timestamp_s)
        while self._frame_times and self._frame_times[0] < e.frame.timestamp_s - 1.0:
            self._frame_times.popleft()
        self._state, self._attempt = e.state, e.attempt
        self._loop_ms = 1e3 * (e.processed_s - e.received_s)
        self._dropped = e.dropped_total
        if "camera_stall" in self._faults:
            self._faults.discard("camera_stall")
        if t - self._last_print_s >= self.every_s:
            self._last_print_s = t
            self._print(self.text(t))

    def _fault(self, e: SafeState) -> None:
        if e.reason in ("camera_stall", "emg_lost"):
            self._faults.add(e.reason)
        self._line(f"live: SAFE STATE ({e.reason}) {e.detail}")

    def text(self, t_s: float) -> str:
        """The status line at session time ``t_s``."""
        n = len(self._frame_times)
        span = self._frame_times[-1] - self._frame_times[0] if n > 1 else 0.0
        fps = (n - 1) / span if span > 0 else 0.0
        state = self._state.name + (f" #{self._attempt}" if self._attempt is not None else "")
        loop = f"{self._loop_ms:.0f} ms" if self._loop_ms is not None else "-"
        cmd = f"{self._cmd_ms:.0f} ms" if self._cmd_ms is not None else "-"
        cam = "STALLED" if "camera_stall" in self._faults else "ok"
        emg = "LOST" if "emg_lost" in self._faults else "ok"
        return (f"live {t_s - self.t0_s:.1f} s | {fps:.1f} fps | {state} | loop {loop} | cmd {cmd} | "
                f"drop {self._dropped} | camera {cam} | emg {emg}")

    def _print(self, text: str) -> None:
        if self.tty:
            pad = max(0, self._width - len(text))
            self.stream.write("\r" + text + " " * pad)
            self._width = len(text)
        else:
            self.stream.write(text + "\n")
        self.stream.flush()

    def _line(self, text: str) -> None:
        if self.tty and self._width:
            self.stream.write("\r" + " " * self._width + "\r")
            self._width = 0
        self.stream.write(text + "\n")
        self.stream.flush()
