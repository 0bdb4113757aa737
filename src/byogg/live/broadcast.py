"""Every event of a session to every observer, and the session's summary of them (the loop's side).

An observer that raises is logged and dropped; the loop goes on. A *critical* observer (the recorder) that
raises is dropped too, and :meth:`Broadcaster.emit` says so: for the loop that is the fault
``recording_error`` (a session does not run unrecorded once a recording was asked).
"""

from __future__ import annotations

import logging
from collections.abc import Sequence
from typing import Any

import numpy as np

from byogg.live.events import FrameProcessed, LiveEvent, SessionObserver
from byogg.live.session_summary import SessionSummary
from byogg.run.attempt import ApproachStep
from byogg.types import ControllerState, RgbFrame

__all__ = ["Broadcaster", "frame_event"]

logger = logging.getLogger(__name__)


class Broadcaster:
    """The session's observers (critical ones first) and its running :class:`SessionSummary`.

    Args:
        observers: receive every event; one that raises is logged and dropped.
        critical: the same, and their failure is reported by :meth:`emit`.
    """

    def __init__(self, observers: Sequence[SessionObserver] = (), critical: Sequence[SessionObserver] = ()) -> None:
        self.observers: list[SessionObserver] = [*critical, *observers]
        self._critical = {id(o) for o in critical}
        self.summary = SessionSummary()

    def emit(self, event: LiveEvent) -> str | None:
        """Give ``event`` to every observer; returns the one-line failure of a critical observer that raised on
        it (None when none did)."""
        self.summary.add(event)
        failure = None
        for obs in list(self.observers):
            try:
                obs.handle(event)
            except Exception as exc:  # an observer never stops the loop; the loop decides about a critical one
                self.observers.remove(obs)
                if id(obs) in self._critical:
                    logger.error("recording failed: %s", exc)
                    failure = failure or f"{type(obs).__name__}: {exc}"
                else:
                    logger.exception("observer %s failed; dropped", type(obs).__name__)
        return failure


def frame_event(
    frame: RgbFrame,
    *,
    received_s: float,
    processed_s: float,
    state: ControllerState,
    attempt: int | None,
    dropped_total: int,
    step: ApproachStep | None = None,
    T_world_cam: Any = None,
) -> FrameProcessed:
    """The :class:`FrameProcessed` of a frame: its pose and candidate from its approach ``step`` (the odometry's
    verdict), or ``T_world_cam`` when given without a step (F0: the identity), or untracked."""
    if step is not None:
        odo, sel = step.track.odometry, step.track.selection
        return FrameProcessed(frame=frame, received_s=received_s, processed_s=processed_s, state=state,
                              attempt=attempt, T_world_cam=np.array(odo.T_world_cam),
                              tracking_ok=bool(odo.tracking_ok), candidate=sel.index,
                              distance_m=float(sel.distance_m), dropped_total=dropped_total)
    return FrameProcessed(frame=frame, received_s=received_s, processed_s=processed_s, state=state, attempt=attempt,
                          T_world_cam=T_world_cam, tracking_ok=T_world_cam is not None, dropped_total=dropped_total)
