"""EMG over a serial line (pyserial): a line protocol a microcontroller can send.

Protocol (device -> host, ASCII, one sample per ``\\n``-terminated line, at most 128 bytes)::

    E <device_time_ms> <open> <close>

``device_time_ms`` is the device's own clock in milliseconds (an integer or a decimal; it must not
go back), ``open`` and ``close`` the two envelopes (decimals, normalised: 1 = the calibrated level;
``open_gain``/``close_gain`` rescale them). Lines starting with ``#`` are comments (logged) and
empty lines are ignored; anything else is malformed: counted, logged (the first few) and skipped,
and after ``max_malformed_lines`` of them the source fails (a wrong baud rate gives nothing else).
Example: ``E 10342 0.12 0.08``.

Clock mapping (:class:`DeviceClock`). The first sample's arrival anchors the device clock on the
session clock, ``t = d + offset`` with ``offset = arrival - d``; since a line can only arrive late,
every later sample that arrives earlier than its mapped time lowers the offset to it, and the
offset is the smallest ``arrival - d`` over the last ``clock_window_s`` (so a slow drift of the
device's clock is followed, and mapped times never pass their arrival). The drift of the
device's clock against the session clock is estimated from the offset's change since the first
window and checked against ``max_drift_ppm`` (a crystal is good to 100 ppm; beyond the limit the
clock, or the line, is not what the protocol assumes and the source fails).

A reader thread reads the port; :meth:`SerialEmg.read` returns every sample since the last call.
Faults: the port vanishes or no sample for ``stall_s``: :class:`~byogg.errors.DeviceNotConnectedError`;
too many malformed lines, the device time going back (the device restarted) or too much drift:
:class:`~byogg.errors.InputError`.
"""

from __future__ import annotations

import logging
import math
import threading
import time
from collections import deque
from dataclasses import dataclass
from typing import Any

from byogg.errors import ByoggError, DeviceNotConnectedError, InputError, require_package
from byogg.hw.serial_port import PORT_ERRORS, open_port
from byogg.hw.sources import EMG, Clock, EmgSample
from byogg.validate import check_finite, check_int, check_positive, fail

__all__ = ["SerialEmgConfig", "SerialEmg", "DeviceClock", "parse_emg_line"]

logger = logging.getLogger(__name__)

MAX_LINE_BYTES = 128
"""A longer line is malformed (its start is dropped up to the next newline)."""

_LOGGED_MALFORMED = 5  # malformed lines quoted in the log; the rest are only counted


def parse_emg_line(line: bytes) -> tuple[float, float, float] | None:
    """``(device_time_s, open, close)`` of one protocol line (without its newline); None for a comment or blank.

    Raises:
        InputError: a malformed line.

    Example:
        >>> parse_emg_line(b"E 1500 0.25 3")
        (1.5, 0.25, 3.0)
    """
    text = line.decode("ascii", errors="replace").strip()
    if not text or text.startswith("#"):
        return None
    parts = text.split()
    if len(parts) != 4 or parts[0] != "E":
        raise InputError(f"serial EMG line: expected 'E <device_time_ms> <open> <close>', got {text[:60]!r}")
    try:
        ms, o, c = (float(p) for p in parts[1:])
    except ValueError:
        raise InputError(f"serial EMG line: expected three numbers after 'E', got {text[:60]!r}") from None
    if not (math.isfinite(ms) and ms >= 0 and math.isfinite(o) and math.isfinite(c)):
        raise InputError(f"serial EMG line: expected a time >= 0 and finite values, got {text[:60]!r}")
    return ms / 1000.0, o, c


class DeviceClock:
    """Maps a device's clock onto the session clock by arrival times (a sliding minimum of the offset).

    Args:
        window_s: the offset is the smallest ``arrival - device_time`` over this many seconds of arrivals.

    Example:
        >>> dc = DeviceClock(window_s=10.0)
        >>> dc.map(0.0, 100.25), dc.map(0.5, 100.5), dc.map(1.0, 101.25)  # the 2nd arrived fastest
        (100.25, 100.5, 101.0)
    """

    def __init__(self, window_s: float) -> None:
        self.window_s = float(window_s)
        self._window: deque[tuple[float, float]] = deque()  # (arrival_s, offset_s), offsets increasing
        self._last_d_s = -math.inf
        self._last_t_s = -math.inf
        self._ref: tuple[float, float] | None = None  # (arrival_s, offset_s) once one window has passed
        self._first_arrival_s: float | None = None
        self.drift_ppm = 0.0
        """The device clock's rate error (positive: it runs slow), parts per million; 0 until two windows passed."""

    @property
    def offset_s(self) -> float:
        """The current offset: session time = device time + offset."""
        return self._window[0][1] if self._window else math.nan

    def map(self, device_s: float, arrival_s: float) -> float:
        """The session time of a sample stamped ``device_s`` that arrived at ``arrival_s`` (non-decreasing).

        Raises:
            InputError: ``device_s`` is before the previous sample's (the device restarted).
        """
        if device_s < self._last_d_s:
            raise InputError(
                f"serial EMG: expected the device time to go on, got {device_s * 1000:.0f} ms after "
                f"{self._last_d_s * 1000:.0f} ms (did the device restart?)"
            )
        self._last_d_s = device_s
        offset = arrival_s - device_s
        w = self._window
        while w and w[-1][1] >= offset:
            w.pop()
        w.append((arrival_s, offset))
        while w[0][0] < arrival_s - self.window_s:
            w.popleft()
        if self._first_arrival_s is None:
            self._first_arrival_s = arrival_s
        elif self._ref is None and arrival_s - self._first_arrival_s >= self.window_s:
            self._ref = (arrival_s, w[0][1])
        if self._ref is not None and arrival_s - self._ref[0] >= self.window_s:
            self.drift_ppm = (w[0][1] - self._ref[1]) / (arrival_s - self._ref[0]) * 1e6
        t_s = max(device_s + w[0][1], self._last_t_s)
        self._last_t_s = t_s
        return t_s


@dataclass(frozen=True, slots=True, kw_only=True)
class SerialEmgConfig:
    """Parameters of :class:`SerialEmg`.

    Attributes:
        port: the serial device (``/dev/ttyUSB0``: a USB-serial adapter on Linux; ``COM4`` on Windows).
        baudrate: line speed in bits per second (115200 carries 8-byte samples at up to ~1 kHz).
        open_gain: multiplies the open channel.
        close_gain: multiplies the close channel.
        max_malformed_lines: the source fails after this many malformed lines.
        clock_window_s: the clock offset is the smallest one over this many seconds (see :class:`DeviceClock`).
        max_drift_ppm: the source fails when the device clock drifts faster than this (checked after
            two windows).
        stall_s: no sample for this long (from ``open()`` or the last sample) is a lost device; 0 = never.
    """

    port: str = "/dev/ttyUSB0"
    baudrate: int = 115200
    open_gain: float = 1.0
    close_gain: float = 1.0
    max_malformed_lines: int = 100
    clock_window_s: float = 10.0
    max_drift_ppm: float = 1000.0
    stall_s: float = 1.0

    def __post_init__(self) -> None:
        if not isinstance(self.port, str) or not self.port:
            fail("port", "a serial device path or name", self.port)
        check_int("baudrate", self.baudrate, min_value=1)
        check_finite("open_gain", self.open_gain)
        check_finite("close_gain", self.close_gain)
        check_int("max_malformed_lines", self.max_malformed_lines, min_value=0)
        check_positive("clock_window_s", self.clock_window_s)
        check_positive("max_drift_ppm", self.max_drift_ppm)
        check_positive("stall_s", self.stall_s, allow_zero=True)


class SerialEmg:
    """EMG samples from a serial device speaking the line protocol; satisfies :class:`~byogg.hw.sources.EmgSource`.

    Nothing is opened until :meth:`open`.

    Args:
        config: port, gains and limits.
    """

    def __init__(self, config: SerialEmgConfig | None = None) -> None:
        self.config = config or SerialEmgConfig()
        self._serial: Any = None
        self._clock: Clock | None = None
        self._thread: threading.Thread | None = None
        self._stop = threading.Event()
        self._lock = threading.Lock()
        self._pending: list[EmgSample] = []
        self._error: ByoggError | None = None
        self._last_arrival_s = 0.0
        self.device_clock = DeviceClock(self.config.clock_window_s)
        self.malformed = 0
        """Malformed lines so far (skipped)."""

    def open(self, clock: Clock) -> None:
        """Open the port (discarding what it buffered) and start the reader thread (idempotent while open).

        Raises:
            DeviceNotConnectedError: the port cannot be opened.
        """
        if self._serial is not None:
            return
        c = self.config
        ser = open_port("serial EMG", c.port, c.baudrate, timeout=0.05)
        try:
            ser.reset_input_buffer()
        except PORT_ERRORS as exc:
            ser.close()
            raise DeviceNotConnectedError(f"serial EMG: cannot use port {c.port!r}: {exc}") from exc
        self._serial, self._clock = ser, clock
        self._pending = []
        self._error = None
        self.malformed = 0
        self.device_clock = DeviceClock(c.clock_window_s)
        self._last_arrival_s = float(clock())
        self._stop.clear()
        self._thread = threading.Thread(target=self._reader, name="byogg-serial-emg", daemon=True)
        self._thread.start()
        logger.info("serial EMG: reading %s at %d baud", c.port, c.baudrate)

    def read(self) -> list[EmgSample]:
        """Every sample received since the last call, on the session clock, in time order.

        Raises:
            DeviceNotConnectedError: not open, the port vanished, or no sample for ``stall_s``.
            InputError: too many malformed lines, the device restarted, or its clock drifts too much.
        """
        if self._serial is None or self._clock is None:
            raise DeviceNotConnectedError("serial EMG: expected an open source, got a closed one (call open())")
        with self._lock:
            out, self._pending = self._pending, []
            error, last_arrival_s = self._error, self._last_arrival_s
        if error is not None:
            raise error
        stall_s = self.config.stall_s
        if not out and stall_s:
            quiet_s = float(self._clock()) - last_arrival_s
            if quiet_s > stall_s:
                raise DeviceNotConnectedError(
                    f"serial EMG on {self.config.port!r}: expected samples, got none for {quiet_s:.2f} s "
                    f"(stall_s {stall_s:g})"
                )
        return out

    def close(self) -> None:
        """Stop the reader (within about 50 ms) and release the port (idempotent)."""
        ser, self._serial = self._serial, None
        if ser is None:
            return
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=1.0)
        self._thread = None
        self._clock = None
        try:
            ser.close()
        except PORT_ERRORS as exc:  # a port that is already gone
            logger.debug("serial EMG: closing the port: %s", exc)

    def __enter__(self) -> SerialEmg:
        self.open(time.monotonic)
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # -- the reader thread -----------------------------------------------------------------
    def _reader(self) -> None:
        ser, clock = self._serial, self._clock
        assert ser is not None and clock is not None  # set by open() before the thread starts
        buf = bytearray()
        try:
            while not self._stop.is_set():
                chunk = ser.read(max(1, ser.in_waiting))
                if not chunk:
                    continue
                arrival_s = float(clock())
                buf.extend(chunk)
                samples = self._parse(buf, arrival_s)
                if samples:
                    with self._lock:
                        self._pending.extend(samples)
                        self._last_arrival_s = arrival_s
        except PORT_ERRORS as exc:  # the device is gone
            self._fail(DeviceNotConnectedError(f"serial EMG: reading {self.config.port!r} failed: {exc}"))
        except InputError as exc:
            self._fail(exc)

    def _fail(self, exc: ByoggError) -> None:
        logger.error("%s", exc)
        with self._lock:
            self._error = exc

    def _parse(self, buf: bytearray, arrival_s: float) -> list[EmgSample]:
        """Take the complete lines out of ``buf`` and turn them into samples."""
        c = self.config
        out: list[EmgSample] = []
        while True:
            nl = buf.find(b"\n")
            if nl < 0:
                if len(buf) > MAX_LINE_BYTES:
                    self._malformed(bytes(buf[:40]) + b"...")
                    buf.clear()
                return out
            line = bytes(buf[:nl])
            del buf[: nl + 1]
            if len(line) > MAX_LINE_BYTES:
                self._malformed(line[:40] + b"...")
                continue
            try:
                parsed = parse_emg_line(line)
            except InputError:
                self._malformed(line)
                continue
            if parsed is None:
                if line.strip().startswith(b"#"):
                    logger.info("serial EMG device says: %s", line.decode("ascii", errors="replace")[1:].strip())
                continue
            device_s, o, k = parsed
            t_s = self.device_clock.map(device_s, arrival_s)
            drift = self.device_clock.drift_ppm
            if abs(drift) > c.max_drift_ppm:
                raise InputError(
                    f"serial EMG on {c.port!r}: expected the device clock within {c.max_drift_ppm:g} ppm of the "
                    f"session clock, got {drift:+.0f} ppm (is device_time_ms in milliseconds?)"
                )
            out.append(EmgSample(t_s, o * c.open_gain, k * c.close_gain))

    def _malformed(self, line: bytes) -> None:
        self.malformed += 1
        if self.malformed <= _LOGGED_MALFORMED:
            logger.warning("serial EMG: skipped a malformed line %r", line[:60])
        if self.malformed > self.config.max_malformed_lines:
            raise InputError(
                f"serial EMG on {self.config.port!r}: expected lines 'E <device_time_ms> <open> <close>', got "
                f"{self.malformed} malformed ones (last {line[:40]!r}; wrong baud rate?)"
            )


@EMG.register("serial", config=SerialEmgConfig, extra="hw", requires=("serial",),
              summary="'E <device_time_ms> <open> <close>' lines from a serial device, clock mapped and checked")
def _make_serial(cfg: SerialEmgConfig) -> SerialEmg:
    """The port is opened by ``open()``, not here."""
    require_package("serial", "hw")
    return SerialEmg(cfg)
