"""A key press as the trigger: an EMG source for desk tests without electrodes.

The source emits samples at ``rate_hz`` on the session clock, both channels at ``rest_level``;
for ``press_s`` after each key press both channels are at ``press_level``, a co-contraction. The
defaults (3.0 for 0.6 s) are above the ``cocontraction`` detector's threshold (2.5, both channels)
and also hold the open channel above the ``open_hold`` detector's 2.0 for longer than its 0.5 s,
so either default trigger fires once per press.

A press is a line: Enter on a terminal's standard input (the default), or a newline written to
any file object given to the source (a pipe in tests) or to the file named by ``input_path``
(a FIFO, for a trigger from another program: ``mkfifo /tmp/trigger``, then ``echo > /tmp/trigger``;
a FIFO is opened read-write so that a writer closing it does not end the input). A reader thread stamps each press with the
session clock when it reads it. End of input means no more presses (the samples go on at rest);
a read error ends the source (:meth:`KeyboardEmg.read` raises
:class:`~byogg.errors.DeviceNotConnectedError`).
"""

from __future__ import annotations

import io
import logging
import math
import os
import select
import stat
import sys
import threading
import time
from collections import deque
from dataclasses import dataclass
from typing import IO, Any

from byogg.errors import DeviceNotConnectedError
from byogg.hw.sources import EMG, Clock, EmgSample
from byogg.validate import check_finite, check_positive, fail

__all__ = ["KeyboardEmgConfig", "KeyboardEmg"]

logger = logging.getLogger(__name__)

_POLL_S = 0.05  # the reader thread checks for close() this often


@dataclass(frozen=True, slots=True, kw_only=True)
class KeyboardEmgConfig:
    """Parameters of :class:`KeyboardEmg`.

    Attributes:
        rate_hz: samples per second.
        rest_level: both channels without a press (normalised units).
        press_level: both channels for ``press_s`` after a press (normalised units, > ``rest_level``).
        press_s: how long a press holds the channels at ``press_level``, seconds.
        input_path: a file to read presses from (e.g. a FIFO); empty = standard input.
    """

    rate_hz: float = 100.0
    rest_level: float = 0.1
    press_level: float = 3.0
    press_s: float = 0.6
    input_path: str = ""

    def __post_init__(self) -> None:
        check_positive("rate_hz", self.rate_hz)
        check_finite("rest_level", self.rest_level)
        check_finite("press_level", self.press_level)
        if not self.press_level > self.rest_level:
            fail("press_level", f"a level above rest_level ({self.rest_level:g})", self.press_level)
        check_positive("press_s", self.press_s)
        if not isinstance(self.input_path, str):
            fail("input_path", "a path (empty = standard input)", self.input_path)


class KeyboardEmg:
    """Key presses as co-contractions; satisfies :class:`~byogg.hw.sources.EmgSource`.

    Args:
        config: rate, levels, press duration and input.
        stream: a file object to read presses from (overrides ``config.input_path``); it is not
            closed by :meth:`close`.
    """

    def __init__(self, config: KeyboardEmgConfig | None = None, *, stream: IO[Any] | None = None) -> None:
        self.config = config or KeyboardEmgConfig()
        self._given_stream = stream
        self._stream: IO[Any] | None = None
        self._owns_stream = False
        self._clock: Clock | None = None
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._presses_s: deque[float] = deque()
        self._n_presses = 0
        self._error: BaseException | None = None
        self._t0_s = 0.0
        self._next_k = 0

    @property
    def presses(self) -> int:
        """Key presses read since :meth:`open`."""
        return self._n_presses

    def open(self, clock: Clock) -> None:
        """Start reading presses; the first sample is at ``clock()`` now (idempotent while open).

        Raises:
            DeviceNotConnectedError: ``input_path`` cannot be opened.
        """
        if self._clock is not None:
            return
        if self._given_stream is not None:
            self._stream, self._owns_stream = self._given_stream, False
        elif self.config.input_path:
            self._stream, self._owns_stream = _open_input(self.config.input_path), True
        else:
            self._stream, self._owns_stream = sys.stdin, False
        self._clock = clock
        self._stop.clear()
        self._presses_s.clear()
        self._n_presses = 0
        self._error = None
        self._t0_s = float(clock())
        self._next_k = 0
        self._thread = threading.Thread(target=self._reader, name="byogg-keyboard-emg", daemon=True)
        self._thread.start()
        logger.info("keyboard EMG: press Enter for a co-contraction (%.1f for %.2f s)",
                    self.config.press_level, self.config.press_s)

    def read(self) -> list[EmgSample]:
        """Every sample due since the last call (the rate grid up to now), in time order.

        Raises:
            DeviceNotConnectedError: not open, or reading the input failed.
        """
        if self._clock is None:
            raise DeviceNotConnectedError("keyboard EMG: expected an open source, got a closed one (call open())")
        if self._error is not None:
            raise DeviceNotConnectedError(f"keyboard EMG: reading the key presses failed: {self._error}")
        c = self.config
        out: list[EmgSample] = []
        with self._lock:
            now_s = float(self._clock())
            last_k = math.floor((now_s - self._t0_s) * c.rate_hz + 1e-9)
            for k in range(self._next_k, last_k + 1):
                t_s = self._t0_s + k / c.rate_hz
                while self._presses_s and self._presses_s[0] + c.press_s <= t_s:
                    self._presses_s.popleft()
                pressed = bool(self._presses_s) and self._presses_s[0] <= t_s
                level = c.press_level if pressed else c.rest_level
                out.append(EmgSample(t_s, level, level))
            self._next_k = max(self._next_k, last_k + 1)
        return out

    def close(self) -> None:
        """Stop the reader (within about 50 ms) and close the input if the source opened it (idempotent)."""
        if self._clock is None:
            return
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=1.0)
        if self._owns_stream and self._stream is not None:
            self._stream.close()
        self._thread = None
        self._stream = None
        self._clock = None

    def __enter__(self) -> KeyboardEmg:
        self.open(time.monotonic)
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # -- the reader thread -----------------------------------------------------------------
    def _press(self, clock: Clock, n: int) -> None:
        with self._lock:  # stamped and stored under the lock read() generates samples with
            t_s = float(clock())
            self._presses_s.extend([t_s] * n)
            self._n_presses += n
        logger.info("keyboard EMG: press at %.3f s", t_s)

    def _reader(self) -> None:
        stream, clock = self._stream, self._clock
        assert clock is not None  # set by open() before the thread starts
        try:
            fd = stream.fileno() if stream is not None else -1
        except (OSError, ValueError, io.UnsupportedOperation):
            fd = -1
        try:
            if fd >= 0:
                self._read_fd(fd, clock)
            else:
                self._read_lines(stream, clock)
        except (OSError, ValueError) as exc:
            self._error = exc
            logger.error("keyboard EMG: reading the key presses failed: %s", exc)

    def _read_fd(self, fd: int, clock: Clock) -> None:
        while not self._stop.is_set():
            ready, _, _ = select.select([fd], [], [], _POLL_S)
            if not ready:
                continue
            try:
                data = os.read(fd, 4096)
            except BlockingIOError:
                continue
            if not data:
                logger.warning("keyboard EMG: end of input, no more key presses")
                return
            if n := data.count(b"\n"):
                self._press(clock, n)

    def _read_lines(self, stream: IO[Any] | None, clock: Clock) -> None:
        while stream is not None and not self._stop.is_set():
            line = stream.readline()
            if not line:
                logger.warning("keyboard EMG: end of input, no more key presses")
                return
            self._press(clock, 1)


def _open_input(path: str) -> IO[bytes]:
    """Open ``path`` for reading presses; a FIFO read-write, so that its writers closing is not an end of input."""
    try:
        fifo = stat.S_ISFIFO(os.stat(path).st_mode)
        fd = os.open(path, (os.O_RDWR | os.O_NONBLOCK) if fifo else os.O_RDONLY)
    except OSError as exc:
        raise DeviceNotConnectedError(f"keyboard EMG: cannot open input_path {path!r}: {exc}") from exc
    return os.fdopen(fd, "rb", buffering=0)


@EMG.register("keyboard", config=KeyboardEmgConfig,
              summary="Enter (or a line on input_path) is a co-contraction: desk tests without electrodes")
def _make_keyboard(cfg: KeyboardEmgConfig) -> KeyboardEmg:
    """Standard input (or ``input_path``) is read from ``open()`` on, not here."""
    return KeyboardEmg(cfg)
