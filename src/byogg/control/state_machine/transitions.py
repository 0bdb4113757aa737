"""The controller's transition function: ``step(snapshot, event) -> (snapshot, actions)``, pure.

No I/O, no clock, no randomness: the :class:`ControllerSnapshot` is the whole state, and the
actions (:mod:`~byogg.control.state_machine.events`) say what is to be done.

Guarantees (checked exhaustively by the tests):

* Every (state, event) pair is handled; nothing raises on a valid event.
* Never stuck: every non-IDLE state has a finite timer (approach timeout, t_grasp, hold,
  release), so a stream of ``TICK`` events with increasing times always ends in IDLE with
  ``GoHome`` as the last hand action. The authors' controller could stay in its approach
  state forever when the frame buffer filled up without a candidate; here the frame budget,
  the approach timeout and lost tracking all lead home.
* Failures (``NO_GRASPS``, tracking lost for longer than ``max_lost_s`` (or, when set, more
  than ``max_lost_frames`` consecutive frames), the frame budget, the approach timeout,
  ``TIMEOUT``) and ``ABORT`` lead via RELEASE (hand home) to IDLE, with a status string (:class:`Outcome`). Perception failures are only
  relevant during APPROACH: once the wrist has moved, a late ``TRACKING_LOST`` or
  ``NO_GRASPS`` does not abort the grasp; ``ABORT`` and ``TIMEOUT`` still do.
* A ``TRIGGER`` while not IDLE is ignored (one run at a time); ``ABORT`` in IDLE re-sends
  ``GoHome``; ``ABORT`` in RELEASE is a no-op (the hand is already going home).

Time: every event carries ``t_s`` (seconds, any monotonic clock). Timers are deadlines;
before an event is handled, every deadline at or before its time fires, in order, at the
deadline's own time (so the fingers close exactly ``t_grasp_s`` after the wrist command, even
if ticks are coarse). An event older than the latest one is handled at the latest time.

Example:
    >>> snap = ControllerSnapshot()
    >>> snap, acts = step(snap, Event.trigger(0.0))
    >>> snap.state.name, [type(a).__name__ for a in acts]
    ('APPROACH', ['RequestGrasps', 'StartOdometry'])
"""

from __future__ import annotations

import logging
from collections.abc import Callable
from dataclasses import dataclass, replace

from byogg.control.state_machine.events import (
    Action,
    CloseFingers,
    Event,
    EventKind,
    GoHome,
    MoveWrist,
    Outcome,
    RequestGrasps,
    RunEnded,
    StartOdometry,
    StopOdometry,
)
from byogg.types import ControllerState, HandCommand
from byogg.validate import check_int, check_positive, fail

__all__ = ["ControllerConfig", "ControllerSnapshot", "step"]

logger = logging.getLogger(__name__)

S = ControllerState


@dataclass(frozen=True, slots=True, kw_only=True)
class ControllerConfig:
    """Timers and budgets of the controller.

    Attributes:
        t_grasp_s: wrist command -> fingers close; authors 2 s (``pipeline.times.closing_fingers``).
        hold_s: fingers closed -> hand home; authors 5 s (``pipeline.times.reset``).
        release_s: time allowed for the hand to reach home before IDLE (the authors' home
            sequence sleeps 3 x 0.2 s); triggers are ignored meanwhile.
        approach_timeout_s: longest approach (trigger -> distance reached) before giving up.
        frame_budget: most frames processed during an approach; authors: the 120-frame buffer.
        max_lost_s: the run fails when tracking has been lost for longer than this, seconds:
            from the last ``TRACKING_OK`` (or the trigger) to a ``TRACKING_LOST`` or a ``TICK``
            while lost; None = no limit in time. The odometry may re-acquire its pose after
            a blur, a blank or dropped frames, so a loss ends the approach only when it lasts.
        max_lost_frames: also fail after more than this many consecutive frames with tracking lost
            (None = no limit in frames).
        thumb_preshape: thumb pre-shape applied before closing (authors ``pinch``); None = none.
    """

    t_grasp_s: float = 2.0
    hold_s: float = 5.0
    release_s: float = 1.0
    approach_timeout_s: float = 15.0
    frame_budget: int = 120
    max_lost_s: float | None = 1.0
    max_lost_frames: int | None = None
    thumb_preshape: str | None = "pinch"

    def __post_init__(self) -> None:
        for name in ("t_grasp_s", "hold_s", "release_s"):
            check_positive(name, getattr(self, name), allow_zero=True)
        check_positive("approach_timeout_s", self.approach_timeout_s)
        check_int("frame_budget", self.frame_budget, min_value=1)
        if self.max_lost_s is not None:
            check_positive("max_lost_s", self.max_lost_s, allow_zero=True)
        if self.max_lost_frames is not None:
            check_int("max_lost_frames", self.max_lost_frames, min_value=0)
        if self.thumb_preshape is not None and not isinstance(self.thumb_preshape, str):
            fail("thumb_preshape", "a string or None", self.thumb_preshape)

    @property
    def max_run_s(self) -> float:
        """Upper bound on trigger -> IDLE when only time passes (for "never stuck" checks)."""
        return self.approach_timeout_s + self.t_grasp_s + self.hold_s + self.release_s


@dataclass(frozen=True, slots=True, kw_only=True)
class ControllerSnapshot:
    """Complete state of the controller (immutable; :func:`step` returns a new one).

    Attributes:
        state: current state.
        t_s: time of the latest event (None before the first).
        entered_s: when the current phase began (None in the initial IDLE).
        deadline_s: when the current phase's timer expires (None in IDLE).
        n_grasps: APPROACH: candidates announced (None = not yet).
        frames: APPROACH: frames processed since the trigger.
        lost_frames: APPROACH: consecutive frames with tracking lost.
        tracked_s: APPROACH: time of the latest ``TRACKING_OK`` (the trigger's before the first).
        fingers_closed: GRASPING: whether ``CloseFingers`` was sent.
        command: GRASPING: the pre-shape being executed.
        status: outcome of the current run once decided (None before that); kept in IDLE as
            the outcome of the last run.
        trigger_source: what started the current/last run.
        runs: number of runs started.
    """

    state: ControllerState = ControllerState.IDLE
    t_s: float | None = None
    entered_s: float | None = None
    deadline_s: float | None = None
    n_grasps: int | None = None
    frames: int = 0
    lost_frames: int = 0
    tracked_s: float | None = None
    fingers_closed: bool = False
    command: HandCommand | None = None
    status: Outcome | None = None
    trigger_source: str = ""
    runs: int = 0


_Result = tuple[ControllerSnapshot, tuple[Action, ...]]


def _enter_release(snap: ControllerSnapshot, t_s: float, status: Outcome, cfg: ControllerConfig) -> _Result:
    """Safe state: (stop odometry if approaching,) hand home, then IDLE after ``release_s``."""
    actions: tuple[Action, ...] = (StopOdometry(), GoHome()) if snap.state is S.APPROACH else (GoHome(),)
    new = replace(
        snap,
        state=S.RELEASE,
        entered_s=t_s,
        deadline_s=t_s + cfg.release_s,
        status=status,
        fingers_closed=False,
        lost_frames=0,
    )
    logger.info("controller: %s -> RELEASE (%s) at t=%.3f s", snap.state.name, status.value, t_s)
    return new, actions


def _fire_timer(snap: ControllerSnapshot, cfg: ControllerConfig) -> _Result:
    """The current phase's deadline has passed: advance one phase at the deadline's time."""
    t = snap.deadline_s
    assert t is not None  # only called with a deadline
    if snap.state is S.APPROACH:
        return _enter_release(snap, t, Outcome.TIMEOUT, cfg)
    if snap.state is S.GRASPING:
        if not snap.fingers_closed:
            assert snap.command is not None
            new = replace(snap, fingers_closed=True, entered_s=t, deadline_s=t + cfg.hold_s)
            return new, (CloseFingers(int(round(snap.command.fingers_cmd)), cfg.thumb_preshape),)
        return _enter_release(snap, t, Outcome.GRASPED, cfg)
    if snap.state is S.RELEASE:
        status = snap.status if snap.status is not None else Outcome.ABORTED
        new = replace(
            snap,
            state=S.IDLE,
            entered_s=t,
            deadline_s=None,
            n_grasps=None,
            frames=0,
            lost_frames=0,
            tracked_s=None,
            fingers_closed=False,
            command=None,
            status=status,
        )
        logger.info("controller: RELEASE -> IDLE (%s) at t=%.3f s", status.value, t)
        return new, (RunEnded(status),)
    # IDLE has no timer; a stray deadline is dropped.
    return replace(snap, deadline_s=None), ()


def _handle_idle(snap: ControllerSnapshot, ev: Event, t: float, cfg: ControllerConfig) -> _Result:
    """IDLE: a trigger starts a run; ABORT re-sends ``GoHome``; the rest is ignored."""
    if ev.kind is EventKind.TRIGGER:
        new = ControllerSnapshot(
            state=S.APPROACH,
            t_s=t,
            entered_s=t,
            deadline_s=t + cfg.approach_timeout_s,
            tracked_s=t,
            trigger_source=ev.source,
            runs=snap.runs + 1,
        )
        logger.info("controller: IDLE -> APPROACH (trigger %r) at t=%.3f s", ev.source, t)
        return new, (RequestGrasps(), StartOdometry())
    if ev.kind is EventKind.ABORT:
        return snap, (GoHome(),)
    return snap, ()


def _lost_too_long(snap: ControllerSnapshot, t: float, cfg: ControllerConfig) -> bool:
    """APPROACH: whether the current loss of tracking (if any) has lasted too long, at time ``t``."""
    if snap.lost_frames == 0:
        return False
    if cfg.max_lost_frames is not None and snap.lost_frames > cfg.max_lost_frames:
        return True
    since = snap.tracked_s if snap.tracked_s is not None else snap.entered_s
    return cfg.max_lost_s is not None and since is not None and t - since > cfg.max_lost_s


def _handle_approach(snap: ControllerSnapshot, ev: Event, t: float, cfg: ControllerConfig) -> _Result:
    """APPROACH: count frames and grasps; the distance reached moves the wrist; failures go home."""
    k = ev.kind
    if k is EventKind.GRASPS_READY:
        return replace(snap, n_grasps=int(ev.n_grasps)), ()
    if k is EventKind.NO_GRASPS:
        return _enter_release(snap, t, Outcome.NO_GRASPS, cfg)
    if k in (EventKind.TRACKING_OK, EventKind.TRACKING_LOST):
        ok = k is EventKind.TRACKING_OK
        frames = snap.frames + 1
        lost = 0 if ok else snap.lost_frames + 1
        new = replace(snap, frames=frames, lost_frames=lost, tracked_s=t if ok else snap.tracked_s)
        if _lost_too_long(new, t, cfg):
            return _enter_release(new, t, Outcome.TRACKING_LOST, cfg)
        if frames > cfg.frame_budget:
            return _enter_release(new, t, Outcome.FRAME_BUDGET, cfg)
        return new, ()
    if k is EventKind.DISTANCE_REACHED:
        if snap.n_grasps is None:
            logger.warning("controller: DISTANCE_REACHED before GRASPS_READY at t=%.3f s; ignored", t)
            return snap, ()
        assert ev.command is not None
        new = replace(
            snap,
            state=S.GRASPING,
            entered_s=t,
            deadline_s=t + cfg.t_grasp_s,
            command=ev.command,
            fingers_closed=False,
            lost_frames=0,
        )
        logger.info("controller: APPROACH -> GRASPING at t=%.3f s (%s)", t, ev.command.as_dict())
        return new, (StopOdometry(), MoveWrist(ev.command))
    if k is EventKind.ABORT:
        return _enter_release(snap, t, ev.reason or Outcome.ABORTED, cfg)
    if k is EventKind.FRAME_BUDGET_EXCEEDED:
        return _enter_release(snap, t, Outcome.FRAME_BUDGET, cfg)
    if k is EventKind.TIMEOUT:
        return _enter_release(snap, t, Outcome.TIMEOUT, cfg)
    if k is EventKind.TICK and _lost_too_long(snap, t, cfg):
        return _enter_release(snap, t, Outcome.TRACKING_LOST, cfg)
    return snap, ()  # TRIGGER (ignored while running), TICK


def _handle_grasping(snap: ControllerSnapshot, ev: Event, t: float, cfg: ControllerConfig) -> _Result:
    """GRASPING: only ABORT and TIMEOUT end the grasp early (the timers do the rest)."""
    if ev.kind is EventKind.ABORT:
        return _enter_release(snap, t, ev.reason or Outcome.ABORTED, cfg)
    if ev.kind is EventKind.TIMEOUT:
        return _enter_release(snap, t, Outcome.TIMEOUT, cfg)
    return snap, ()  # perception events are stale once the wrist moved; TRIGGER ignored


def _handle_release(snap: ControllerSnapshot, ev: Event, t: float, cfg: ControllerConfig) -> _Result:
    """RELEASE: the hand is going home; everything waits for the release timer."""
    return snap, ()


_HANDLERS: dict[ControllerState, Callable[[ControllerSnapshot, Event, float, ControllerConfig], _Result]] = {
    S.IDLE: _handle_idle,
    S.APPROACH: _handle_approach,
    S.GRASPING: _handle_grasping,
    S.RELEASE: _handle_release,
}
"""The transition table proper: the handler of each state, called after the timers."""


def step(snapshot: ControllerSnapshot, event: Event, config: ControllerConfig | None = None) -> _Result:
    """The transition function: no I/O, no clock, no randomness.

    Args:
        snapshot: current state.
        event: the input.
        config: timers and budgets (default :class:`ControllerConfig`).

    Returns:
        ``(new_snapshot, actions)``: the actions in the order they are to be carried out
        (timer actions first, then those of the event).

    Example:
        >>> cmd = HandCommand(wps_deg=0, wfe_deg=0, fingers=0.5, wps_cmd=0, wfe_cmd=60, fingers_cmd=50)
        >>> s, _ = step(ControllerSnapshot(), Event.trigger(0.0))
        >>> s, _ = step(s, Event.grasps_ready(0.5, 10))
        >>> s, a = step(s, Event.distance_reached(3.0, cmd))
        >>> s.state.name, [type(x).__name__ for x in a]
        ('GRASPING', ['StopOdometry', 'MoveWrist'])
        >>> s, a = step(s, Event.tick(5.0))
        >>> a
        (CloseFingers(fingers_cmd=50, thumb='pinch'),)
    """
    cfg = config or ControllerConfig()
    t = float(event.t_s)
    if snapshot.t_s is not None and t < snapshot.t_s:
        logger.debug(
            "controller: event %s at t=%.3f s is older than t=%.3f s; handled at the latter",
            event.kind.name,
            t,
            snapshot.t_s,
        )
        t = snapshot.t_s
    snap = replace(snapshot, t_s=t)
    actions: list[Action] = []
    # Expire timers in order, each at its own deadline (a coarse tick may pass several).
    while snap.deadline_s is not None and snap.deadline_s <= t:
        snap, acts = _fire_timer(snap, cfg)
        actions.extend(acts)
    snap, acts = _HANDLERS[snap.state](snap, event, t, cfg)
    actions.extend(acts)
    return snap, tuple(actions)
