"""Frames and EMG samples in capture-time order, as a replay sees them.

A replay feeds the controller every EMG sample captured up to a frame's time before it takes that frame, so
the reference frame F0 is the first frame captured at or after the trigger sample. Live, the EMG samples of a
frame's time may arrive after the frame (an EMG stream's delivery lag: LSL chunks, a serial line's buffer).
:class:`EmgAligner` keeps the frames that arrive outside an approach until the samples up to their capture
time are in, or until they waited ``wait_s``; then the loop takes them in order, each after its samples.

Example:
    >>> a = EmgAligner(wait_s=0.1)
    >>> a.hold("frame@1.00", 1.00, received_s=1.01)
    >>> a.ready(now_s=1.02, emg_done=False)        # no sample up to 1.00 yet: the frame waits
    []
    >>> a.add([EmgSample(0.99, 0.1, 0.1), EmgSample(1.005, 0.1, 0.1)])
    >>> a.ready(now_s=1.03, emg_done=False)
    [('frame@1.00', 1.01)]
    >>> [s.t_s for s in a.samples_up_to(1.00)]
    [0.99]
"""

from __future__ import annotations

import logging
import math
from collections import deque
from collections.abc import Iterable
from typing import Any

from byogg.hw.sources import EmgSample

__all__ = ["EmgAligner"]

logger = logging.getLogger(__name__)


FUTURE_TOLERANCE_S = 0.1
"""A sample may be stamped at most this long after its receipt (the session clock); later is implausible."""


class EmgAligner:
    """The EMG samples not yet given to the controller, and the frames waiting for theirs.

    Args:
        wait_s: the longest a frame waits for the samples up to its capture time.
    """

    def __init__(self, wait_s: float) -> None:
        self.wait_s = float(wait_s)
        self._samples: deque[EmgSample] = deque()
        self._frames: deque[tuple[Any, float, float]] = deque()  # (frame, capture_s, received_s)
        self.last_sample_s = -math.inf
        self.out_of_order = 0
        self.rejected = 0  # samples stamped after their receipt, or with a negative envelope

    def plausible(self, samples: Iterable[EmgSample], now_s: float) -> list[EmgSample]:
        """The samples that can be true, in order; the others are dropped and counted (:attr:`rejected`): one
        stamped more than ``FUTURE_TOLERANCE_S`` after ``now_s`` (its receipt: a source's clock mapping gone
        wrong; kept, it would make every later sample look out of order) or with a negative envelope (a
        rectified envelope is >= 0)."""
        out, bad = [], 0
        for s in samples:
            if s.t_s > now_s + FUTURE_TOLERANCE_S or s.open < 0.0 or s.close < 0.0:
                bad += 1
                continue
            out.append(s)
        if bad:
            first = self.rejected == 0
            self.rejected += bad
            if first or self.rejected % 100 < bad:
                logger.warning("EMG: %d implausible samples dropped so far (stamped in the future or negative)",
                               self.rejected)
        return out

    def add(self, samples: Iterable[EmgSample]) -> None:
        """New samples (a sample older than the previous one is dropped and counted: detectors need order)."""
        for s in samples:
            if s.t_s < self.last_sample_s:
                self.out_of_order += 1
                if self.out_of_order == 1 or self.out_of_order % 100 == 0:
                    logger.warning("EMG: %d samples older than their predecessor dropped", self.out_of_order)
                continue
            self.last_sample_s = s.t_s
            self._samples.append(s)

    def hold(self, frame: Any, capture_s: float, *, received_s: float) -> None:
        """A frame to take once its samples are in."""
        self._frames.append((frame, float(capture_s), float(received_s)))

    @property
    def waiting(self) -> int:
        """Frames held."""
        return len(self._frames)

    def ready(self, now_s: float, *, emg_done: bool) -> list[tuple[Any, float]]:
        """The held frames to take now, in order, as ``(frame, received_s)``: those whose samples are in, or that
        waited ``wait_s``, or all when no more samples will come (``emg_done``)."""
        out = []
        while self._frames:
            frame, capture_s, received_s = self._frames[0]
            if not emg_done and self.last_sample_s < capture_s and now_s - received_s < self.wait_s:
                break
            self._frames.popleft()
            out.append((frame, received_s))
        return out

    def take_all(self) -> list[tuple[Any, float]]:
        """Every held frame, in order, as ``(frame, received_s)`` (they follow F0: approach frames now)."""
        out = [(f, r) for f, _, r in self._frames]
        self._frames.clear()
        return out

    def samples_up_to(self, t_s: float) -> list[EmgSample]:
        """The buffered samples captured at or before ``t_s``, in order (taken out of the buffer)."""
        out = []
        while self._samples and self._samples[0].t_s <= t_s:
            out.append(self._samples.popleft())
        return out
