"""Inputs and outputs of the controller's state machine: events in, actions out (plain data).

Build events with the class methods (``Event.tick(t)``, ``Event.grasps_ready(t, n)`` ...); the
actions are carried out by the :class:`~byogg.control.state_machine.controller.Controller` (hand
actions, :data:`HAND_ACTIONS`) or by the pipeline (the others).
"""

from __future__ import annotations

import enum
import math
import numbers
from dataclasses import dataclass

from byogg.errors import InputError
from byogg.types import HandCommand

__all__ = [
    "EventKind",
    "Event",
    "Outcome",
    "Action",
    "RequestGrasps",
    "StartOdometry",
    "StopOdometry",
    "MoveWrist",
    "CloseFingers",
    "GoHome",
    "RunEnded",
    "HAND_ACTIONS",
]


class EventKind(enum.Enum):
    """What happened (the payload, if any, is in :class:`Event`)."""

    TRIGGER = "trigger"  # start signal: EMG co-contraction / open-hold / double-peak / manual
    GRASPS_READY = "grasps_ready"  # payload n_grasps >= 1
    NO_GRASPS = "no_grasps"  # the grasp generator returned nothing
    TRACKING_OK = "tracking_ok"  # one processed frame, pose known
    TRACKING_LOST = "tracking_lost"  # one processed frame, pose unknown
    DISTANCE_REACHED = "distance_reached"  # payload: the HandCommand of the selected grasp
    TICK = "tick"  # time passes (drives the timers)
    ABORT = "abort"  # manual stop (payload: optional reason)
    FRAME_BUDGET_EXCEEDED = "frame_budget_exceeded"  # the source ran out of frames / buffer
    TIMEOUT = "timeout"  # an external watchdog fired


class Outcome(str, enum.Enum):
    """Status of a run (a ``str``, so it serialises as its value)."""

    GRASPED = "grasped"
    NO_GRASPS = "no_grasps"
    TRACKING_LOST = "tracking_lost"
    TIMEOUT = "timeout"
    FRAME_BUDGET = "frame_budget"
    ABORTED = "aborted"
    DRIVER_ERROR = "driver_error"
    NOT_REACHED = "not_reached"  # the recording ended during the approach (replays)
    NOT_TRIGGERED = "not_triggered"  # the recording ended before any start trigger (replays)

    def __str__(self) -> str:
        return self.value


@dataclass(frozen=True, slots=True, kw_only=True)
class Event:
    """One input of the state machine.

    Build events with the class methods (``Event.tick(t)``, ``Event.grasps_ready(t, n)`` ...).

    Attributes:
        kind: what happened.
        t_s: when, seconds (any monotonic clock, the same for every event of a run).
        n_grasps: ``GRASPS_READY`` only: number of candidates (>= 1).
        command: ``DISTANCE_REACHED`` only: pre-shape of the selected grasp.
        source: ``TRIGGER`` only: what fired it (``"cocontraction"``, ``"manual"`` ...).
        reason: ``ABORT`` only: the status to report (default :attr:`Outcome.ABORTED`).

    Raises:
        InputError: on a non-finite time or a missing/invalid payload.
    """

    kind: EventKind
    t_s: float
    n_grasps: int = 0
    command: HandCommand | None = None
    source: str = ""
    reason: Outcome | None = None

    def __post_init__(self) -> None:
        if not isinstance(self.kind, EventKind):
            raise InputError(f"event kind: expected an EventKind, got {self.kind!r}")
        if not isinstance(self.t_s, numbers.Real) or not math.isfinite(self.t_s):
            raise InputError(f"event t_s: expected a finite number of seconds, got {self.t_s!r}")
        if self.kind is EventKind.GRASPS_READY and (
            not isinstance(self.n_grasps, numbers.Integral) or self.n_grasps < 1
        ):
            raise InputError(
                f"GRASPS_READY: expected n_grasps >= 1 (use NO_GRASPS for none), got {self.n_grasps!r}"
            )
        if self.kind is EventKind.DISTANCE_REACHED and not isinstance(self.command, HandCommand):
            raise InputError(
                f"DISTANCE_REACHED: expected a HandCommand payload, got {type(self.command).__name__}"
            )
        if self.reason is not None and not isinstance(self.reason, Outcome):
            raise InputError(f"ABORT reason: expected an Outcome, got {self.reason!r}")

    @classmethod
    def trigger(cls, t_s: float, source: str = "manual") -> Event:
        return cls(kind=EventKind.TRIGGER, t_s=t_s, source=source)

    @classmethod
    def grasps_ready(cls, t_s: float, n_grasps: int) -> Event:
        return cls(kind=EventKind.GRASPS_READY, t_s=t_s, n_grasps=n_grasps)

    @classmethod
    def no_grasps(cls, t_s: float) -> Event:
        return cls(kind=EventKind.NO_GRASPS, t_s=t_s)

    @classmethod
    def tracking(cls, t_s: float, ok: bool) -> Event:
        return cls(kind=EventKind.TRACKING_OK if ok else EventKind.TRACKING_LOST, t_s=t_s)

    @classmethod
    def distance_reached(cls, t_s: float, command: HandCommand) -> Event:
        return cls(kind=EventKind.DISTANCE_REACHED, t_s=t_s, command=command)

    @classmethod
    def tick(cls, t_s: float) -> Event:
        return cls(kind=EventKind.TICK, t_s=t_s)

    @classmethod
    def abort(cls, t_s: float, reason: Outcome | None = None) -> Event:
        return cls(kind=EventKind.ABORT, t_s=t_s, reason=reason)

    @classmethod
    def frame_budget_exceeded(cls, t_s: float) -> Event:
        return cls(kind=EventKind.FRAME_BUDGET_EXCEEDED, t_s=t_s)

    @classmethod
    def timeout(cls, t_s: float) -> Event:
        return cls(kind=EventKind.TIMEOUT, t_s=t_s)


# actions (data; the Controller or the pipeline carries them out)


@dataclass(frozen=True, slots=True)
class Action:
    """Base class of the controller's outputs."""


@dataclass(frozen=True, slots=True)
class RequestGrasps(Action):
    """Take the current frame as the reference F0 and compute depth -> cloud -> grasps (pipeline)."""


@dataclass(frozen=True, slots=True)
class StartOdometry(Action):
    """Start visual odometry from F0 (pipeline)."""


@dataclass(frozen=True, slots=True)
class StopOdometry(Action):
    """Stop visual odometry (pipeline)."""


@dataclass(frozen=True, slots=True)
class MoveWrist(Action):
    """Send the wrist (WPS, WFE) to ``command``; the fingers stay open (hand)."""

    command: HandCommand


@dataclass(frozen=True, slots=True)
class CloseFingers(Action):
    """Apply the thumb pre-shape (if any) and close the fingers to ``fingers_cmd`` (hand)."""

    fingers_cmd: int
    thumb: str | None = None


@dataclass(frozen=True, slots=True)
class GoHome(Action):
    """Open the fingers and send the wrist home (hand)."""


@dataclass(frozen=True, slots=True)
class RunEnded(Action):
    """The run is over and the controller is IDLE again, with this status (pipeline)."""

    status: Outcome


HAND_ACTIONS: tuple[type[Action], ...] = (MoveWrist, CloseFingers, GoHome)
"""Actions the :class:`Controller` executes on the hand; the others go to the pipeline."""
