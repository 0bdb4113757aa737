"""EMG envelope -> trigger events (the start signal of a grasp, "ptrigger" in the authors' code).

Signals are two EMG *envelopes* in normalised units (the amplitudes the Hannes firmware
reports; the authors compare them with fixed thresholds of about 2.0-2.5 and do no filtering
of their own). In the authors' hand the close muscle is channel 0 and the open muscle
channel 1; in a sequence's ``emg.csv`` (header ``t_s,open,close``) the columns are named.
:func:`split_channels` maps a raw channel vector onto (open, close).

Every detector is a small stateful object with

* ``update(t_s, open, close) -> bool``: True on the one sample where the trigger fires;
* ``reset()``: forget all history.

Timestamps must not decrease (:class:`~byogg.errors.InputError` otherwise). A NaN sample
counts as "below threshold". Detectors are sample-rate agnostic: every duration is a time
in seconds, not a number of samples.

Detectors (registered in :data:`TRIGGER`):

* ``cocontraction`` (:class:`CoContractionDetector`, the authors' default): both channels
  above 2.5 in the same sample. Added: an optional minimum hold time (default 0 = the
  authors' behaviour) and re-arming: after firing, the detector fires again only once the
  co-contraction has ended *and* a refractory period has passed, so one co-contraction gives
  exactly one event.
* ``open_hold`` (:class:`OpenHoldDetector`): the open channel above 2.0 for 0.5 s without
  interruption.
* ``double_peak`` (:class:`DoublePeakDetector`): two rises of the open channel of at least
  2.0 (prominence) within 1.0 s.
* ``manual`` (:class:`ManualTrigger`): an explicit :meth:`ManualTrigger.fire` call.

:class:`EmgFingerControl` is the authors' optional proportional finger control used while
the controller is idle.

Example:
    >>> det = CoContractionDetector()
    >>> [det.update(t, o, c) for t, o, c in [(0.0, 0.1, 0.1), (0.1, 3.0, 3.0), (0.2, 3.0, 3.0)]]
    [False, True, False]
"""

from __future__ import annotations

import logging
import math
from collections import deque
from collections.abc import Sequence
from dataclasses import dataclass
from typing import ClassVar, Protocol, runtime_checkable

import numpy as np

from byogg.errors import InputError, ShapeError
from byogg.registry import Registry
from byogg.validate import check_finite, check_pair, check_positive

__all__ = [
    "TriggerDetector",
    "TRIGGER",
    "CoContractionConfig",
    "CoContractionDetector",
    "OpenHoldConfig",
    "OpenHoldDetector",
    "DoublePeakConfig",
    "DoublePeakDetector",
    "ManualTriggerConfig",
    "ManualTrigger",
    "EmgFingerControlConfig",
    "EmgFingerControl",
    "detect_events",
    "split_channels",
]

logger = logging.getLogger(__name__)

_EPS_S = 1e-9  # tolerance on time comparisons (timestamps such as k * 0.1 are inexact)


@runtime_checkable
class TriggerDetector(Protocol):
    """Turns a stream of EMG envelope samples into trigger events."""

    def update(self, t_s: float, open: float, close: float) -> bool:
        """Process one sample; True on the sample where the trigger fires."""
        ...

    def reset(self) -> None:
        """Forget all history."""
        ...


TRIGGER: Registry[TriggerDetector] = Registry("trigger")
"""Registry of trigger detectors (names: ``cocontraction``, ``open_hold``, ``double_peak``, ``manual``)."""


class _Clock:
    """Checks that sample times do not decrease and reports the gap since the last sample."""

    __slots__ = ("last_t_s",)

    def __init__(self) -> None:
        self.last_t_s: float | None = None

    def advance(self, t_s: float) -> float:
        """Return the gap to the previous sample (inf for the first one)."""
        t_s = float(t_s)
        if not math.isfinite(t_s):
            raise InputError(f"EMG sample time: expected a finite number, got {t_s!r}")
        if self.last_t_s is None:
            self.last_t_s = t_s
            return math.inf
        if t_s < self.last_t_s:
            raise InputError(f"EMG sample time: expected >= {self.last_t_s} s (non-decreasing), got {t_s} s")
        gap = t_s - self.last_t_s
        self.last_t_s = t_s
        return gap


class _HoldLatch:
    """Fires once when a boolean condition has held for ``hold_s``; re-arms on release + refractory."""

    __slots__ = ("hold_s", "refractory_s", "max_gap_s", "_run_start_s", "_armed", "_quiet_until_s")

    def __init__(self, hold_s: float, refractory_s: float, max_gap_s: float) -> None:
        self.hold_s = hold_s
        self.refractory_s = refractory_s
        self.max_gap_s = max_gap_s
        self.reset()

    def reset(self) -> None:
        self._run_start_s: float | None = None
        self._armed = True
        self._quiet_until_s = -math.inf

    def update(self, t_s: float, gap_s: float, condition: bool) -> bool:
        if not condition:
            self._run_start_s = None
            self._armed = True
            return False
        if self._run_start_s is None or gap_s > self.max_gap_s:
            # a new run (or a data dropout, which breaks "continuously")
            self._run_start_s = t_s
        if not self._armed or t_s < self._quiet_until_s - _EPS_S:
            return False
        if t_s - self._run_start_s >= self.hold_s - _EPS_S:
            self._armed = False
            self._quiet_until_s = t_s + self.refractory_s
            return True
        return False


# --------------------------------------------------------------------------------------------
# co-contraction


@dataclass(frozen=True, slots=True, kw_only=True)
class CoContractionConfig:
    """Parameters of :class:`CoContractionDetector`.

    Attributes:
        threshold_norm: both channels must be strictly above this (normalised units);
            authors: 2.5 (``ptrigger.cocontr.cocontr_thresh``).
        min_hold_s: the co-contraction must last this long before it fires (debounce);
            0 = fire on the first sample above threshold (the authors' behaviour).
        refractory_s: after an event, no new event for this long. Independently of it, a new
            event also needs the co-contraction to end first (one co-contraction, one event).
        max_gap_s: a gap between samples longer than this breaks a hold (data dropout).
    """

    threshold_norm: float = 2.5
    min_hold_s: float = 0.0
    refractory_s: float = 1.0
    max_gap_s: float = 0.5

    def __post_init__(self) -> None:
        check_finite("threshold_norm", self.threshold_norm)
        check_positive("min_hold_s", self.min_hold_s, allow_zero=True)
        check_positive("refractory_s", self.refractory_s, allow_zero=True)
        check_positive("max_gap_s", self.max_gap_s)


class CoContractionDetector:
    """Both channels above threshold in the same sample (optionally held ``min_hold_s``).

    Args:
        config: parameters; defaults are the authors' operating point plus a 1 s refractory.
    """

    kind: ClassVar[str] = "cocontraction"

    def __init__(self, config: CoContractionConfig | None = None) -> None:
        self.config = config or CoContractionConfig()
        self._clock = _Clock()
        self._latch = _HoldLatch(self.config.min_hold_s, self.config.refractory_s, self.config.max_gap_s)

    def update(self, t_s: float, open: float, close: float) -> bool:
        """Process one sample.

        Args:
            t_s: sample time, seconds, non-decreasing.
            open: open-channel envelope, normalised units.
            close: close-channel envelope, normalised units.

        Returns:
            True on the sample where a co-contraction is recognised.

        Raises:
            InputError: if ``t_s`` is not finite or decreases.
        """
        gap = self._clock.advance(t_s)
        thr = self.config.threshold_norm
        return self._latch.update(float(t_s), gap, bool(open > thr and close > thr))

    def reset(self) -> None:
        """Forget all history."""
        self._clock = _Clock()
        self._latch.reset()


# --------------------------------------------------------------------------------------------
# open hold


@dataclass(frozen=True, slots=True, kw_only=True)
class OpenHoldConfig:
    """Parameters of :class:`OpenHoldDetector`.

    Attributes:
        threshold_norm: the open channel must stay strictly above this; authors: 2.0
            (``ptrigger.hold.emg_thresh``).
        hold_s: for this long without interruption; authors: 0.5 (``ptrigger.hold.keep_last_s``).
        refractory_s: after an event, no new event for this long (a new event also needs the
            open channel to drop below threshold first).
        max_gap_s: a gap between samples longer than this breaks the hold. The authors accept
            a hold only when the samples covering 0.5 s span at most 1.0 s, i.e. no gap above 0.5 s.
    """

    threshold_norm: float = 2.0
    hold_s: float = 0.5
    refractory_s: float = 1.0
    max_gap_s: float = 0.5

    def __post_init__(self) -> None:
        check_finite("threshold_norm", self.threshold_norm)
        check_positive("hold_s", self.hold_s)
        check_positive("refractory_s", self.refractory_s, allow_zero=True)
        check_positive("max_gap_s", self.max_gap_s)


class OpenHoldDetector:
    """Open channel above threshold continuously for ``hold_s``.

    Fires on the first sample whose time is at least ``hold_s`` after the first sample of an
    uninterrupted run above threshold (so with samples every 1/30 s it fires 0.5 s after the
    onset, to within one sample).
    """

    kind: ClassVar[str] = "open_hold"

    def __init__(self, config: OpenHoldConfig | None = None) -> None:
        self.config = config or OpenHoldConfig()
        self._clock = _Clock()
        self._latch = _HoldLatch(self.config.hold_s, self.config.refractory_s, self.config.max_gap_s)

    def update(self, t_s: float, open: float, close: float) -> bool:
        """Process one sample (``close`` is ignored); see :meth:`CoContractionDetector.update`."""
        gap = self._clock.advance(t_s)
        return self._latch.update(float(t_s), gap, bool(open > self.config.threshold_norm))

    def reset(self) -> None:
        """Forget all history."""
        self._clock = _Clock()
        self._latch.reset()


# --------------------------------------------------------------------------------------------
# double peak


@dataclass(frozen=True, slots=True, kw_only=True)
class DoublePeakConfig:
    """Parameters of :class:`DoublePeakDetector`.

    Attributes:
        prominence_norm: a peak is a rise of the open channel of at least this much above the
            lowest value of the preceding ``window_s``; authors: 2.0 (``double_peak.prominence``).
        window_s: both peaks must be recognised within this time; authors: 1.0
            (``double_peak.keep_last_s``).
        release_norm: between two peaks the signal must fall at least this far below the first
            peak's maximum, so a rise in two steps (a "staircase", or a noisy rise) is one peak.
            The authors split the buffer into strictly increasing runs, which any dip breaks.
        refractory_s: after an event, peaks are ignored for this long.
    """

    prominence_norm: float = 2.0
    window_s: float = 1.0
    release_norm: float = 1.0
    refractory_s: float = 1.0

    def __post_init__(self) -> None:
        check_positive("prominence_norm", self.prominence_norm)
        check_positive("window_s", self.window_s)
        check_positive("release_norm", self.release_norm)
        check_positive("refractory_s", self.refractory_s, allow_zero=True)


class DoublePeakDetector:
    """Two peaks of the open channel within ``window_s``.

    Streaming peak picking with hysteresis: while *rising*, a peak is recognised on the sample
    where the signal is ``prominence_norm`` above the minimum of the last ``window_s``; the
    detector then *falls* (tracks the maximum) until the signal is ``release_norm`` below it,
    and rises again. The trigger fires on the sample where the second peak is recognised, if
    the first one was recognised at most ``window_s`` before. The authors additionally require
    the hand to be open, a check on a finger position their code never updates (always true);
    it is not reproduced.
    """

    kind: ClassVar[str] = "double_peak"

    def __init__(self, config: DoublePeakConfig | None = None) -> None:
        self.config = config or DoublePeakConfig()
        self.reset()

    def reset(self) -> None:
        """Forget all history."""
        self._clock = _Clock()
        self._rising = True
        self._window: deque[tuple[float, float]] = deque()  # (t_s, value), values increasing: sliding min
        self._peak_max = -math.inf
        self._peaks_s: deque[float] = deque()
        self._quiet_until_s = -math.inf

    def update(self, t_s: float, open: float, close: float) -> bool:
        """Process one sample (``close`` is ignored); see :meth:`CoContractionDetector.update`."""
        self._clock.advance(t_s)
        t_s = float(t_s)
        x = float(open)
        if not math.isfinite(x):
            return False
        cfg = self.config
        if self._rising:
            # sliding-window minimum over [t - window_s, t] (monotonic deque)
            while self._window and self._window[-1][1] >= x:
                self._window.pop()
            self._window.append((t_s, x))
            while self._window[0][0] < t_s - cfg.window_s - _EPS_S:
                self._window.popleft()
            if x - self._window[0][1] >= cfg.prominence_norm:
                self._rising = False
                self._peak_max = x
                self._window.clear()
                return self._on_peak(t_s)
            return False
        self._peak_max = max(self._peak_max, x)
        if self._peak_max - x >= cfg.release_norm:
            self._rising = True
            self._window.clear()
            self._window.append((t_s, x))
        return False

    def _on_peak(self, t_s: float) -> bool:
        if t_s < self._quiet_until_s - _EPS_S:
            return False
        while self._peaks_s and self._peaks_s[0] < t_s - self.config.window_s - _EPS_S:
            self._peaks_s.popleft()
        self._peaks_s.append(t_s)
        if len(self._peaks_s) >= 2:
            self._peaks_s.clear()
            self._quiet_until_s = t_s + self.config.refractory_s
            return True
        return False


# --------------------------------------------------------------------------------------------
# manual


@dataclass(frozen=True, slots=True, kw_only=True)
class ManualTriggerConfig:
    """:class:`ManualTrigger` has no parameters."""


class ManualTrigger:
    """A trigger fired by an explicit call (keyboard, RPC, a test), not by the EMG signal.

    :meth:`fire` arms it; the next :meth:`update` returns True once.
    """

    kind: ClassVar[str] = "manual"

    def __init__(self, config: ManualTriggerConfig | None = None) -> None:
        self.config = config or ManualTriggerConfig()
        self._pending = False

    def fire(self) -> None:
        """Request one trigger event (delivered by the next :meth:`update`)."""
        self._pending = True

    def update(self, t_s: float = 0.0, open: float = 0.0, close: float = 0.0) -> bool:
        """True once after each :meth:`fire` (the signal is ignored)."""
        fired, self._pending = self._pending, False
        return fired

    def reset(self) -> None:
        """Drop a pending request."""
        self._pending = False


# --------------------------------------------------------------------------------------------
# EMG finger control while idle (the authors' HannesFingersController)


@dataclass(frozen=True, slots=True, kw_only=True)
class EmgFingerControlConfig:
    """Parameters of :class:`EmgFingerControl` (defaults: the authors' ``hannes.fingers`` / ``emg`` keys).

    Attributes:
        open_threshold_norm: open channel must exceed this to open (authors 2.0, compared as int 2).
        close_threshold_norm: close channel must exceed this to close.
        max_speed_cmd: command units per sample at full channel range (authors 8).
        open_gain: gain when opening (authors 0.5).
        close_gain: gain when closing (authors 1.0).
        channel_range_norm: channel value that means "full range" (authors 1).
        min_cmd: lowest finger command (open), authors 0.
        max_cmd: highest finger command (closed), authors 70.
    """

    open_threshold_norm: float = 2.0
    close_threshold_norm: float = 2.0
    max_speed_cmd: float = 8.0
    open_gain: float = 0.5
    close_gain: float = 1.0
    channel_range_norm: float = 1.0
    min_cmd: int = 0
    max_cmd: int = 70

    def __post_init__(self) -> None:
        for name in ("open_threshold_norm", "close_threshold_norm"):
            check_finite(name, getattr(self, name))
        check_positive("max_speed_cmd", self.max_speed_cmd)
        check_positive("open_gain", self.open_gain)
        check_positive("close_gain", self.close_gain)
        check_positive("channel_range_norm", self.channel_range_norm)
        check_pair("min_cmd/max_cmd", (self.min_cmd, self.max_cmd), strict=True)


class EmgFingerControl:
    """Proportional EMG control of the finger position (integrated velocity), as the authors'.

    Each sample: if open > close and open > its threshold, the position decreases by
    ``max_speed * open_gain * open / channel_range``; else if close > its threshold it increases
    by ``max_speed * close_gain * close / channel_range``; then it is clipped to the range.
    (The authors truncate the thresholds to integers; here they are used as given.)
    """

    def __init__(self, config: EmgFingerControlConfig | None = None, *, position_cmd: float = 0.0) -> None:
        self.config = config or EmgFingerControlConfig()
        self._initial = float(position_cmd)
        self.position_cmd = float(np.clip(position_cmd, self.config.min_cmd, self.config.max_cmd))

    def update(self, open: float, close: float) -> int:
        """Process one sample; returns the finger command to send (rounded)."""
        c = self.config
        k = c.max_speed_cmd / c.channel_range_norm
        if open > close and open > c.open_threshold_norm:
            self.position_cmd -= k * c.open_gain * float(open)
        elif close > c.close_threshold_norm:
            self.position_cmd += k * c.close_gain * float(close)
        self.position_cmd = float(np.clip(self.position_cmd, c.min_cmd, c.max_cmd))
        return int(round(self.position_cmd))

    def reset(self) -> None:
        """Back to the initial position."""
        self.position_cmd = float(np.clip(self._initial, self.config.min_cmd, self.config.max_cmd))


# --------------------------------------------------------------------------------------------
# helpers


def split_channels(
    values: Sequence[float] | np.ndarray, *, open_ch: int = 1, close_ch: int = 0
) -> tuple[float, float]:
    """Pick (open, close) out of a raw channel vector.

    Args:
        values: (C,) EMG envelopes as the device reports them (normalised units).
        open_ch: index of the open channel (authors: 1).
        close_ch: index of the close channel (authors: 0).

    Returns:
        ``(open, close)`` as floats.

    Raises:
        ShapeError: if the vector has too few channels.

    Example:
        >>> split_channels([0.5, 3.0, 0.0])
        (3.0, 0.5)
    """
    v = np.asarray(values, dtype=np.float64).reshape(-1)
    need = max(open_ch, close_ch) + 1
    if v.size < need:
        raise ShapeError(
            f"EMG channels: expected at least {need} values, got {v.size}", expected=(need,), actual=v.shape
        )
    return float(v[open_ch]), float(v[close_ch])


def detect_events(emg: np.ndarray, detector: TriggerDetector, *, reset: bool = True) -> list[float]:
    """Run ``detector`` over a recorded signal and return the trigger times.

    Args:
        emg: (N, 3) float, columns ``t_s, open, close`` (the ``emg.csv`` layout), times in
            seconds, non-decreasing.
        detector: any :class:`TriggerDetector`.
        reset: reset the detector first (default).

    Returns:
        Times (seconds) of the samples where the detector fired, in order.

    Raises:
        ShapeError: if ``emg`` is not (N, 3).
        InputError: if the times decrease.

    Example:
        >>> sig = np.array([[0.0, 0.1, 0.1], [0.1, 3.0, 3.0], [0.2, 3.0, 3.0], [0.3, 0.1, 0.1]])
        >>> detect_events(sig, CoContractionDetector())
        [0.1]
    """
    arr = np.asarray(emg, dtype=np.float64)
    if arr.ndim != 2 or arr.shape[1] != 3:
        raise ShapeError(
            f"emg: expected shape (N, 3) with columns t_s, open, close, got {arr.shape}",
            expected=("N", 3),
            actual=arr.shape,
        )
    if reset:
        detector.reset()
    return [float(t) for t, o, c in arr if detector.update(float(t), float(o), float(c))]


# --------------------------------------------------------------------------------------------
# registration


@TRIGGER.register(
    "cocontraction",
    config=CoContractionConfig,
    summary="both EMG channels above threshold (authors' default)",
)
def _make_cocontraction(cfg: CoContractionConfig) -> CoContractionDetector:
    return CoContractionDetector(cfg)


@TRIGGER.register("open_hold", config=OpenHoldConfig, summary="open channel above threshold for a hold time")
def _make_open_hold(cfg: OpenHoldConfig) -> OpenHoldDetector:
    return OpenHoldDetector(cfg)


@TRIGGER.register("double_peak", config=DoublePeakConfig, summary="two open-channel peaks within a window")
def _make_double_peak(cfg: DoublePeakConfig) -> DoublePeakDetector:
    return DoublePeakDetector(cfg)


@TRIGGER.register("manual", config=ManualTriggerConfig, summary="explicit fire() call (keyboard, RPC)")
def _make_manual(cfg: ManualTriggerConfig) -> ManualTrigger:
    return ManualTrigger(cfg)
