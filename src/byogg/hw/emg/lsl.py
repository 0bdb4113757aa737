"""EMG from a Lab Streaming Layer stream (pylsl): an amplifier's envelopes on the session clock.

:meth:`LslEmg.open` finds the stream by name (``stream_name``; ``stream_type`` then also has to
match) or else by type (``resolve_byprop``, up to ``resolve_timeout_s``), opens an inlet on it (no
silent recovery: a lost stream is an error, not a pause) and reads the two channels by index. The
first stream found is used; when several match, the others are named in a warning.

Time mapping. LSL stamps each sample with the sender's ``local_clock()`` (seconds, the sending
machine's monotonic clock). ``inlet.time_correction()`` is the offset that maps the sender's clock
onto this machine's ``pylsl.local_clock()``; liblsl re-estimates it in the background (every 2 s
by default) and :meth:`LslEmg.read` uses the latest estimate. The session clock's offset to
``local_clock()`` is measured once in :meth:`LslEmg.open`, with the two clocks read back to back::

    t_session = t_lsl + time_correction + (session_clock - local_clock)|open

Its error is the sum of: the time-correction estimate (liblsl: below 1 ms on a wired network,
about 0.2 ms empirically; 0 to a few microseconds when the sender is on this machine); the
offset measurement (half the time between the two ``local_clock()`` reads around the session
clock's, a few microseconds, reported as ``offset_error_s``); the rate difference between the
session clock and ``local_clock()`` since ``open()`` (none when the session clock is
``time.monotonic``: on Linux both read ``CLOCK_MONOTONIC``); and whatever the sender's stamps
miss (an amplifier's own buffering, which no receiver can see). Mapped times are made
non-decreasing (a time-correction update never makes a sample older than the one before).

Faults: no stream found, the stream lost (``LostError``), or no sample for ``stall_s``:
:class:`~byogg.errors.DeviceNotConnectedError`. Non-finite values are skipped and counted.

LSL finds streams by UDP multicast and broadcast on the local network (liblsl's ``lsl_api.cfg``
decides where; see docs/hardware.md).
"""

from __future__ import annotations

import logging
import math
import time
from dataclasses import dataclass
from typing import Any

from byogg.errors import ConfigError, DeviceNotConnectedError, InputError, require_package
from byogg.hw.sources import EMG, Clock, EmgSample
from byogg.validate import check_finite, check_int, check_positive, fail

__all__ = ["LslEmgConfig", "LslEmg"]

logger = logging.getLogger(__name__)

_CHUNK = 1024  # samples per pull_chunk call; read() pulls until a call returns fewer


@dataclass(frozen=True, slots=True, kw_only=True)
class LslEmgConfig:
    """Parameters of :class:`LslEmg`.

    Attributes:
        stream_name: the LSL stream's name; empty = find it by ``stream_type`` alone.
        stream_type: the LSL stream's type (``EMG`` by convention); empty = any (needs a name).
        open_channel: index of the opening muscle's channel in the stream (the authors' hand: 1).
        close_channel: index of the closing muscle's channel (the authors' hand: 0).
        open_gain: multiplies the open channel (to normalised units: 1 = the calibrated level).
        close_gain: multiplies the close channel.
        resolve_timeout_s: how long :meth:`LslEmg.open` searches for the stream (and waits for it
            to open and for the first time-correction estimate).
        max_buffer_s: the inlet keeps at most this many seconds of samples (at the stream's nominal
            rate) between two reads; liblsl drops older ones.
        stall_s: no sample for this long is a lost stream; 0 = never.
    """

    stream_name: str = ""
    stream_type: str = "EMG"
    open_channel: int = 1
    close_channel: int = 0
    open_gain: float = 1.0
    close_gain: float = 1.0
    resolve_timeout_s: float = 5.0
    max_buffer_s: int = 10
    stall_s: float = 1.0

    def __post_init__(self) -> None:
        for name in ("stream_name", "stream_type"):
            if not isinstance(getattr(self, name), str):
                fail(name, "a string", getattr(self, name))
        if not (self.stream_name or self.stream_type):
            fail("stream_name", "a stream name, or a stream_type to search by", self.stream_name)
        check_int("open_channel", self.open_channel, min_value=0)
        check_int("close_channel", self.close_channel, min_value=0)
        if self.open_channel == self.close_channel:
            fail("close_channel", f"a channel other than open_channel ({self.open_channel})", self.close_channel)
        check_finite("open_gain", self.open_gain)
        check_finite("close_gain", self.close_gain)
        check_positive("resolve_timeout_s", self.resolve_timeout_s)
        check_int("max_buffer_s", self.max_buffer_s, min_value=1)
        check_positive("stall_s", self.stall_s, allow_zero=True)


class LslEmg:
    """Two EMG channels of an LSL stream; satisfies :class:`~byogg.hw.sources.EmgSource`.

    Nothing touches the network until :meth:`open`.

    Args:
        config: which stream, which channels, gains and timeouts.
    """

    def __init__(self, config: LslEmgConfig | None = None) -> None:
        self.config = config or LslEmgConfig()
        self._lsl: Any = None
        self._inlet: Any = None
        self._clock: Clock | None = None
        self._stream_desc = ""
        self._time_correction_s = 0.0
        self._offset_s = 0.0
        self.offset_error_s = 0.0
        """Bound on the error of the session-clock offset measured by :meth:`open`, seconds."""
        self.skipped = 0
        """Samples with a non-finite value on either channel (not returned)."""
        self._last_t_s = -math.inf
        self._last_arrival_s = 0.0
        self._warned_far = False

    @property
    def time_correction_s(self) -> float:
        """The latest time-correction estimate (sender's clock to ``local_clock``), seconds."""
        return self._time_correction_s

    @property
    def stream(self) -> str:
        """The stream in use (name, type, source id, host), once open."""
        return self._stream_desc

    def open(self, clock: Clock) -> None:
        """Find the stream, open an inlet and measure the clock offsets (idempotent while open).

        Raises:
            DeviceNotConnectedError: no matching stream within ``resolve_timeout_s``, or it does not open.
            ConfigError: a channel index beyond the stream's channels.
            InputError: a stream of strings.
        """
        if self._inlet is not None:
            return
        lsl = require_package("pylsl", "hw")
        c = self.config
        prop, value = ("name", c.stream_name) if c.stream_name else ("type", c.stream_type)
        wanted = f"name {c.stream_name!r}" if c.stream_name else f"type {c.stream_type!r}"
        if c.stream_name and c.stream_type:
            wanted += f" and type {c.stream_type!r}"
        infos = lsl.resolve_byprop(prop, value, minimum=1, timeout=c.resolve_timeout_s)
        if c.stream_name and c.stream_type:
            infos = [i for i in infos if i.type() == c.stream_type]
        if not infos:
            raise DeviceNotConnectedError(
                f"LSL EMG: expected a stream with {wanted}, found none within {c.resolve_timeout_s:g} s "
                f"(resolve_byprop({prop!r}, {value!r}) on the LSL network that lsl_api.cfg defines)"
            )
        info = infos[0]
        desc = f"{info.name()!r} (type {info.type()!r}, source {info.source_id()!r}, host {info.hostname()!r})"
        if len(infos) > 1:
            others = ", ".join(f"{i.name()!r}@{i.hostname()}" for i in infos[1:])
            logger.warning("LSL EMG: %d streams match %s; using %s, not %s", len(infos), wanted, desc, others)
        n = info.channel_count()
        if max(c.open_channel, c.close_channel) >= n:
            raise ConfigError(
                f"open_channel/close_channel: expected indices below the stream's {n} channels, "
                f"got {c.open_channel}/{c.close_channel} (stream {desc})"
            )
        if info.channel_format() == lsl.cf_string:
            raise InputError(f"LSL EMG: expected a numeric stream, got a stream of strings ({desc})")
        inlet = lsl.StreamInlet(info, max_buflen=c.max_buffer_s, recover=False)
        try:
            inlet.open_stream(timeout=c.resolve_timeout_s)
            self._time_correction_s = float(inlet.time_correction(timeout=c.resolve_timeout_s))
        except (lsl.util.TimeoutError, lsl.util.LostError) as exc:
            inlet.close_stream()
            raise DeviceNotConnectedError(f"LSL EMG: stream {desc} found but did not open: {exc}") from exc
        before = lsl.local_clock()
        session = float(clock())
        after = lsl.local_clock()
        self._offset_s = session - 0.5 * (before + after)
        self.offset_error_s = 0.5 * (after - before)
        self._lsl, self._inlet, self._clock, self._stream_desc = lsl, inlet, clock, desc
        self._last_t_s = -math.inf
        self._last_arrival_s = session
        self.skipped = 0
        self._warned_far = False
        logger.info("LSL EMG: stream %s, channels open=%d close=%d, time correction %.6f s, "
                    "session offset %.6f s (+-%.1e)", desc, c.open_channel, c.close_channel,
                    self._time_correction_s, self._offset_s, self.offset_error_s)

    def read(self) -> list[EmgSample]:
        """Every sample received since the last call, on the session clock, in time order.

        Raises:
            DeviceNotConnectedError: not open, the stream was lost, or no sample for ``stall_s``.
        """
        if self._inlet is None or self._clock is None:
            raise DeviceNotConnectedError("LSL EMG: expected an open source, got a closed one (call open())")
        lsl, inlet, c = self._lsl, self._inlet, self.config
        rows: list[Any] = []
        stamps: list[float] = []
        try:
            while True:
                chunk, ts = inlet.pull_chunk(timeout=0.0, max_samples=_CHUNK)
                if ts:
                    rows.extend(chunk)
                    stamps.extend(ts)
                if len(ts) < _CHUNK:
                    break
            try:
                self._time_correction_s = float(inlet.time_correction(timeout=0.0))
            except lsl.util.TimeoutError:
                pass  # keep the previous estimate
        except lsl.util.LostError as exc:
            raise DeviceNotConnectedError(f"LSL EMG: the stream {self._stream_desc} was lost ({exc})") from exc
        now_s = float(self._clock())
        if not stamps:
            if c.stall_s and now_s - self._last_arrival_s > c.stall_s:
                raise DeviceNotConnectedError(
                    f"LSL EMG: expected samples from {self._stream_desc}, got none for "
                    f"{now_s - self._last_arrival_s:.2f} s (stall_s {c.stall_s:g})"
                )
            return []
        self._last_arrival_s = now_s
        shift_s = self._time_correction_s + self._offset_s
        out: list[EmgSample] = []
        for row, t_lsl in zip(rows, stamps, strict=True):
            o = float(row[c.open_channel]) * c.open_gain
            k = float(row[c.close_channel]) * c.close_gain
            if not (math.isfinite(o) and math.isfinite(k)):
                self.skipped += 1
                continue
            t_s = max(float(t_lsl) + shift_s, self._last_t_s)
            self._last_t_s = t_s
            out.append(EmgSample(t_s, o, k))
        if out and not self._warned_far and abs(now_s - out[-1].t_s) > 1.0:
            self._warned_far = True
            logger.warning("LSL EMG: the newest sample maps to %.3f s, %.3f s from now: does the sender stamp "
                           "with pylsl.local_clock()?", out[-1].t_s, out[-1].t_s - now_s)
        return out

    def close(self) -> None:
        """Close the inlet (idempotent)."""
        inlet, self._inlet = self._inlet, None
        self._clock = None
        if inlet is not None:
            inlet.close_stream()

    def __enter__(self) -> LslEmg:
        self.open(time.monotonic)
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


@EMG.register("lsl", config=LslEmgConfig, extra="hw", requires=("pylsl",),
              summary="two channels of a Lab Streaming Layer stream found by name or type, on the session clock")
def _make_lsl(cfg: LslEmgConfig) -> LslEmg:
    """The stream is searched for by ``open()``, not here."""
    require_package("pylsl", "hw")
    return LslEmg(cfg)
