"""The controller: feeds events to the pure :func:`~byogg.control.state_machine.transitions.step`,
executes the hand actions on a driver and hands the others to the pipeline.
"""

from __future__ import annotations

import logging
from collections.abc import Callable
from dataclasses import dataclass
from typing import Protocol, runtime_checkable

from byogg.control.emg import TriggerDetector
from byogg.control.state_machine.events import (
    HAND_ACTIONS,
    Action,
    CloseFingers,
    Event,
    EventKind,
    MoveWrist,
    Outcome,
)
from byogg.control.state_machine.transitions import ControllerConfig, ControllerSnapshot, step
from byogg.errors import ByoggError, DeviceNotConnectedError
from byogg.types import ControllerState, HandCommand
from byogg.validate import fail

__all__ = ["HandActuator", "Transition", "Controller"]

logger = logging.getLogger(__name__)


@runtime_checkable
class HandActuator(Protocol):
    """What the controller needs of a hand driver (``byogg.hw.Prosthesis`` satisfies it)."""

    def send(self, cmd: HandCommand) -> None: ...

    def close_fingers(self, fingers_cmd: int, *, thumb: str | None = None) -> None: ...

    def go_home(self) -> None: ...


@dataclass(frozen=True, slots=True)
class Transition:
    """One logged step that changed the state or produced actions."""

    t_s: float
    event: EventKind
    from_state: ControllerState
    to_state: ControllerState
    actions: tuple[Action, ...]


class Controller:
    """Feeds events to :func:`step`, executes hand actions, hands the rest to the pipeline.

    The hand must already be connected (use the driver as a context manager around the
    controller's life). A driver error (a :class:`~byogg.errors.ByoggError` other than
    :class:`~byogg.errors.DeviceNotConnectedError`, which is a programming error and is
    re-raised) ends the run as ``ABORT(driver_error)``; errors while homing after that are
    logged only.

    Args:
        hand: driver executing ``MoveWrist``/``CloseFingers``/``GoHome``; None = dry run
            (actions are only returned).
        config: timers and budgets.
        trigger: detector used by :meth:`update_emg` (e.g. ``CoContractionDetector()``).
        on_action: called with every non-hand action (``RequestGrasps``, ``StartOdometry``,
            ``StopOdometry``, ``RunEnded``), in order.
    """

    def __init__(
        self,
        hand: HandActuator | None = None,
        config: ControllerConfig | None = None,
        *,
        trigger: TriggerDetector | None = None,
        on_action: Callable[[Action], None] | None = None,
    ) -> None:
        self.hand = hand
        self.config = config or ControllerConfig()
        self.trigger_detector = trigger
        self.on_action = on_action
        self._snap = ControllerSnapshot()
        self.transitions: list[Transition] = []

    # -- state ---------------------------------------------------------------------------
    @property
    def snapshot(self) -> ControllerSnapshot:
        return self._snap

    @property
    def state(self) -> ControllerState:
        return self._snap.state

    @property
    def status(self) -> Outcome | None:
        return self._snap.status

    @property
    def now_s(self) -> float | None:
        """Time of the latest event (a clock for a simulated driver replaying a recording)."""
        return self._snap.t_s

    def reset(self) -> None:
        """Back to the initial IDLE (the hand is not moved); clears the log and the detector."""
        self._snap = ControllerSnapshot()
        self.transitions.clear()
        if self.trigger_detector is not None:
            self.trigger_detector.reset()

    # -- events ---------------------------------------------------------------------------
    def handle(self, event: Event) -> tuple[Action, ...]:
        """Step the state machine with ``event`` and carry out the resulting actions.

        Returns:
            Every action produced (including those of a driver-error abort).
        """
        before = self._snap
        self._snap, actions = step(self._snap, event, self.config)
        self._log(event, before, actions)
        done = self._execute(actions, event.t_s)
        return done

    def _log(self, event: Event, before: ControllerSnapshot, actions: tuple[Action, ...]) -> None:
        if actions or before.state is not self._snap.state:
            self.transitions.append(
                Transition(
                    self._snap.t_s if self._snap.t_s is not None else event.t_s,
                    event.kind,
                    before.state,
                    self._snap.state,
                    actions,
                )
            )

    def _execute(self, actions: tuple[Action, ...], t_s: float) -> tuple[Action, ...]:
        for i, action in enumerate(actions):
            try:
                self._do(action)
            except DeviceNotConnectedError:
                raise
            except ByoggError:
                logger.exception("controller: hand driver failed on %s; aborting the run", action)
                before = self._snap
                self._snap, abort_actions = step(
                    self._snap, Event.abort(t_s, Outcome.DRIVER_ERROR), self.config
                )
                self._log(Event.abort(t_s, Outcome.DRIVER_ERROR), before, abort_actions)
                for a in abort_actions:
                    try:
                        self._do(a)
                    except DeviceNotConnectedError:
                        raise
                    except ByoggError:
                        logger.exception("controller: hand driver failed again on %s", a)
                return actions[: i + 1] + abort_actions
        return actions

    def _do(self, action: Action) -> None:
        if isinstance(action, HAND_ACTIONS):
            if self.hand is None:
                return
            if isinstance(action, MoveWrist):
                self.hand.send(action.command)
            elif isinstance(action, CloseFingers):
                self.hand.close_fingers(action.fingers_cmd, thumb=action.thumb)
            else:
                self.hand.go_home()
        elif self.on_action is not None:
            self.on_action(action)

    # -- conveniences ---------------------------------------------------------------------
    def tick(self, t_s: float) -> tuple[Action, ...]:
        return self.handle(Event.tick(t_s))

    def trigger(self, t_s: float, source: str = "manual") -> tuple[Action, ...]:
        return self.handle(Event.trigger(t_s, source))

    def abort(self, t_s: float, reason: Outcome | None = None) -> tuple[Action, ...]:
        return self.handle(Event.abort(t_s, reason))

    def grasps_ready(self, t_s: float, n_grasps: int) -> tuple[Action, ...]:
        """``GRASPS_READY(n)`` for n >= 1, ``NO_GRASPS`` for 0."""
        return self.handle(Event.grasps_ready(t_s, n_grasps) if n_grasps > 0 else Event.no_grasps(t_s))

    def tracking(self, t_s: float, ok: bool) -> tuple[Action, ...]:
        return self.handle(Event.tracking(t_s, ok))

    def distance_reached(self, t_s: float, command: HandCommand) -> tuple[Action, ...]:
        return self.handle(Event.distance_reached(t_s, command))

    def update_emg(self, t_s: float, open: float, close: float) -> tuple[Action, ...]:
        """Feed one EMG sample: a trigger if the detector fires, else a tick.

        The detector sees every sample (so its refractory logic works in any state); a
        trigger outside IDLE is ignored by the state machine.

        Raises:
            ConfigError: if the controller has no trigger detector.
        """
        if self.trigger_detector is None:
            fail("trigger", "a TriggerDetector for update_emg", None)
        if self.trigger_detector.update(t_s, open, close):
            source = getattr(self.trigger_detector, "kind", type(self.trigger_detector).__name__)
            return self.handle(Event.trigger(t_s, source))
        return self.handle(Event.tick(t_s))
