"""The shared-autonomy controller: a pure transition function and a thin executor.

States (:class:`~byogg.types.ControllerState`)::

    IDLE --TRIGGER--> APPROACH --DISTANCE_REACHED(cmd)--> GRASPING --timers--> RELEASE --timer--> IDLE
                          |                                    |
                          +--- failure / ABORT / timeout ------+------> RELEASE (hand home) -> IDLE

* IDLE: hand at home, waiting for the start signal (an EMG trigger or a manual one).
* APPROACH: the reference frame was taken (``RequestGrasps``), odometry runs
  (``StartOdometry``); the user moves the hand towards the object. It waits for the grasps
  (``GRASPS_READY(n)``), counts frames (one ``TRACKING_OK``/``TRACKING_LOST`` per processed
  frame) and ends on ``DISTANCE_REACHED`` (the pipeline computed the :class:`HandCommand` of
  the selected grasp and passes it as the event payload; the controller never computes it).
* GRASPING: the wrist was sent to the pre-shape (``MoveWrist``); after ``t_grasp_s`` the
  fingers close (``CloseFingers``); after ``hold_s`` more the run ends with status
  ``"grasped"``.
* RELEASE: ``GoHome`` was sent (fingers open, wrist home); after ``release_s`` the controller
  is IDLE again and emits ``RunEnded(status)``.

Its parts:

- :mod:`~byogg.control.state_machine.events`: the events in and the actions out (data);
- :mod:`~byogg.control.state_machine.transitions`: :class:`ControllerConfig`,
  :class:`ControllerSnapshot` and :func:`step`, the transition table as a pure function (its
  guarantees and its handling of time are documented there);
- :mod:`~byogg.control.state_machine.controller`: :class:`Controller`, which executes the
  actions on a :class:`HandActuator`.
"""

from byogg.control.state_machine.controller import Controller, HandActuator, Transition
from byogg.control.state_machine.events import (
    HAND_ACTIONS,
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
from byogg.control.state_machine.transitions import ControllerConfig, ControllerSnapshot, step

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
    "ControllerConfig",
    "ControllerSnapshot",
    "step",
    "HandActuator",
    "Transition",
    "Controller",
]
