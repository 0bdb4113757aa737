"""A camera's frame timestamps on the host's system clock, mapped onto the session clock.

A RealSense frame in the ``global_time`` domain carries the device's capture timestamp converted by the SDK to
the host's OS system clock (milliseconds, the clock of Python's ``time.time``). The session clock is another
clock (``time.monotonic``, or a test's), so :class:`SystemTimeMap` measures the offset between the two and
gives each frame ``session = device_s + offset``: the capture time, earlier than the frame's arrival in the
capture thread by the transport delay (which the arrival time would hide from the latency figures).

The offset is estimated at the first ``n_estimate`` frames: at each, the session clock is read before and
after the system clock, a pair further apart than ``max_read_gap_s`` (the thread was preempted between the
reads) is not used, and the offset is the median of the pairs kept (so one late read does not move it).
Each mapped time is checked against the frame's arrival: a capture cannot come after its arrival
(``tolerance_s``) nor more than ``max_age_s`` before it. A frame that fails (the device's clock is not in step
with this host's, or the system clock was stepped) gets its arrival time instead, is counted in
:attr:`SystemTimeMap.fallbacks`, and the offset is estimated again from the next frames. Mapped times strictly
increase (a time not after the previous frame's becomes the next float after it). Written here because it is a few lines on two clocks the SDK does not relate to each other.
"""

from __future__ import annotations

import logging
import math
import statistics
import time
from collections.abc import Callable

from byogg.validate import check_int, check_positive

__all__ = ["SystemTimeMap"]

logger = logging.getLogger(__name__)


class SystemTimeMap:
    """Maps capture timestamps on the host's system clock onto the session clock (module docstring).

    Args:
        session_clock: the session clock, seconds.
        system_clock: the host's OS system clock, seconds (``time.time``; a test's fake).
        n_estimate: frames whose clock reads estimate the offset.
        max_read_gap_s: a pair of session-clock reads around the system clock further apart is not used.
        max_age_s: a capture more than this before its arrival is not believed.
        tolerance_s: a capture up to this after its arrival is taken as at its arrival (clock read rounding).

    Example:
        >>> m = SystemTimeMap(lambda: 5.0, system_clock=lambda: 1000.0)  # session = system - 995 s
        >>> round(m.map(999.97, arrival_s=5.0), 6)  # captured 30 ms before it arrived
        4.97
    """

    def __init__(
        self,
        session_clock: Callable[[], float],
        *,
        system_clock: Callable[[], float] = time.time,
        n_estimate: int = 15,
        max_read_gap_s: float = 0.001,
        max_age_s: float = 0.5,
        tolerance_s: float = 0.002,
    ) -> None:
        check_int("SystemTimeMap.n_estimate", n_estimate, min_value=1)
        for name, value in (("max_read_gap_s", max_read_gap_s), ("max_age_s", max_age_s),
                            ("tolerance_s", tolerance_s)):
            check_positive(f"SystemTimeMap.{name}", value)
        self.session_clock, self.system_clock = session_clock, system_clock
        self.n_estimate, self.max_read_gap_s = int(n_estimate), float(max_read_gap_s)
        self.max_age_s, self.tolerance_s = float(max_age_s), float(tolerance_s)
        self._samples: list[float] = []
        self._last_s = -float("inf")
        self.offset_s: float | None = None
        """Session time minus system time (None before the first usable pair of reads)."""
        self.fallbacks = 0
        """Frames that got their arrival time because their mapped capture time was not believable."""

    def _sample(self) -> None:
        before = self.session_clock()
        system = self.system_clock()
        after = self.session_clock()
        if after - before <= self.max_read_gap_s:
            self._samples.append(0.5 * (before + after) - system)
            self.offset_s = statistics.median(self._samples)

    def map(self, device_s: float, arrival_s: float) -> float:
        """The session time of a frame captured at ``device_s`` (system clock) that arrived at ``arrival_s``."""
        if len(self._samples) < self.n_estimate:
            self._sample()
        t_s = arrival_s if self.offset_s is None else device_s + self.offset_s
        if not arrival_s - self.max_age_s <= t_s <= arrival_s + self.tolerance_s:
            self.fallbacks += 1
            if self.fallbacks == 1 or self.fallbacks % 100 == 0:
                logger.warning("camera timestamps: a capture %.3f s from its arrival is not believable; the "
                               "arrival time is used (%d frame(s) so far) and the clock offset estimated again",
                               t_s - arrival_s, self.fallbacks)
            self._samples.clear()
            self.offset_s = None
            t_s = arrival_s
        t_s = min(t_s, arrival_s)
        if t_s <= self._last_s:  # a capture cannot precede the previous one's: just after it
            t_s = math.nextafter(self._last_s, math.inf)
        self._last_s = t_s
        return t_s
