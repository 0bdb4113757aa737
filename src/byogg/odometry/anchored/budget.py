"""The per-frame time budget of the ``anchored`` odometer: which deferrable steps fit before the frame's deadline.

The pose of a frame (KLT, PnP, the gates) is never cut. Its upkeep can wait for a later frame without losing
anything but time: a keyframe's new corners and their anchoring (the tracks it tops up are still there on the
next frame, which asks for a keyframe again), a map keyframe (the viewpoint stays new), a relocalisation
attempt during a loss (the next lost frame tries again). Each such step starts only when the time left before
the deadline covers its recent cost (an exponential average of its last runs, wall time); otherwise it is
deferred and counted. A step waits at most :data:`MAX_WAIT_FRAMES` frames in a row, and an urgent one (a
keyframe when the tracks are about to run out) never waits: a budget spreads the upkeep over frames, it does
not drop it (on a machine too slow for the budget, deferring every keyframe and every relocalisation would
lose the track for good). Without a deadline every step runs, and the odometer does exactly what it does
without a budget.
"""

from __future__ import annotations

import time
from collections import Counter
from collections.abc import Iterator
from contextlib import contextmanager

__all__ = ["StepBudget", "DEFERRABLE", "MAX_WAIT_FRAMES"]

#: the steps that may wait for a later frame
DEFERRABLE = ("keyframe", "map_keyframe", "relocalise")

#: most frames in a row a step waits before it runs whatever the time left
MAX_WAIT_FRAMES = 2

_ALPHA = 0.3  # weight of the newest run in a step's cost estimate


class StepBudget:
    """Deadline bookkeeping of one odometer (``time.perf_counter`` seconds).

    Attributes:
        deadline_s: the current frame's deadline, or None (no budget: every step runs).
        deferred: the steps deferred on the current frame, in order.
        counts: steps deferred since :meth:`reset`, by name.
    """

    def __init__(self) -> None:
        self.deadline_s: float | None = None
        self.deferred: list[str] = []
        self.counts: Counter[str] = Counter()
        self._cost_s: dict[str, float] = {}
        self._waiting: Counter[str] = Counter()  # frames in a row each step has waited

    def reset(self) -> None:
        """Forget the counts and the costs (a new approach)."""
        self.deadline_s = None
        self.deferred = []
        self.counts = Counter()
        self._cost_s = {}
        self._waiting = Counter()

    def begin(self, deadline_s: float | None) -> None:
        """A new frame with this deadline (None: no budget)."""
        self.deadline_s = deadline_s
        self.deferred = []

    def allows(self, step: str, urgent: bool = False) -> bool:
        """Whether ``step`` runs now: no deadline, it fits before the deadline, it is ``urgent``, or it has
        waited :data:`MAX_WAIT_FRAMES` frames in a row (recorded as deferred when it does not run)."""
        if (
            self.deadline_s is None
            or urgent
            or self._waiting[step] >= MAX_WAIT_FRAMES
            or self.deadline_s - time.perf_counter() >= self._cost_s.get(step, 0.0)
        ):
            self._waiting[step] = 0
            return True
        self._waiting[step] += 1
        self.deferred.append(step)
        self.counts[step] += 1
        return False

    @contextmanager
    def timed(self, step: str) -> Iterator[None]:
        """Measure a run of ``step`` into its cost estimate."""
        t0 = time.perf_counter()
        try:
            yield
        finally:
            dt = time.perf_counter() - t0
            old = self._cost_s.get(step)
            self._cost_s[step] = dt if old is None else (1.0 - _ALPHA) * old + _ALPHA * dt
