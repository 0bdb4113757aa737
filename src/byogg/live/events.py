"""What a live session reports as it runs: one event type per thing that happens, and their observers.

The real-time loop (``byogg.live.loop``) calls every :class:`SessionObserver` with each event, on the
loop's thread and in time order. An observer must return quickly (the recorder and the live view hand
the work to a background thread); an exception inside one is logged and that observer is dropped, the
control loop goes on. All times are on the session clock (seconds, ``byogg.hw.sources.Clock``).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Protocol, runtime_checkable

import numpy as np
from numpy.typing import NDArray

from byogg.hw.sources import EmgSample
from byogg.pipeline import Reference
from byogg.run.result import RunResult
from byogg.types import ControllerState, HandCommand, RgbFrame

__all__ = [
    "AttemptEnded",
    "CommandSent",
    "EmgReceived",
    "FrameProcessed",
    "LiveEvent",
    "ReferenceReady",
    "SafeState",
    "SessionEnded",
    "SessionObserver",
    "SessionStarted",
    "Transition",
]


@dataclass(frozen=True)
class SessionStarted:
    """The session opened its sources and its hand.

    Attributes:
        t_s: session time.
        components: component names (``camera``, ``emg``, ``hand``, ``depth``, ``grasps``, ``odometry``).
        config: the complete resolved configuration (a TOML table, as ``OUT/config.toml`` holds it).
        intrinsics_K_px: (3, 3) the camera's intrinsics; ``size_wh`` its frame size.
        size_wh: (width, height) of the frames in pixels.
        fps: the camera's nominal rate.
    """

    t_s: float
    components: dict[str, str]
    config: dict[str, Any]
    intrinsics_K_px: NDArray[np.float64]
    size_wh: tuple[int, int]
    fps: float


@dataclass(frozen=True)
class FrameProcessed:
    """One camera frame the loop took (the newest one; older ones were dropped).

    Attributes:
        frame: the frame (``timestamp_s`` = its capture time, ``index`` = the source's counter).
        received_s: when the loop got it; ``processed_s`` when odometry, selection and controller were done.
        state: the controller's state after this frame.
        attempt: the attempt this frame belongs to (None while IDLE).
        T_world_cam: (4, 4) the camera pose in the attempt's world (F0 camera), None when not tracking.
        tracking_ok: the odometry's verdict (False when not tracking).
        candidate: index of the selected candidate grasp (None when none).
        distance_m: its centre's distance to the camera (inf when none).
        dropped_total: frames dropped since the session started, never processed: by the camera (a newer
            frame replaced them) or by the loop (approach frames the worker left out to catch up).
    """

    frame: RgbFrame
    received_s: float
    processed_s: float
    state: ControllerState
    attempt: int | None = None
    T_world_cam: NDArray[np.float64] | None = None
    tracking_ok: bool = False
    candidate: int | None = None
    distance_m: float = float("inf")
    dropped_total: int = 0


@dataclass(frozen=True)
class EmgReceived:
    """EMG samples read in one loop tick (every sample, in time order)."""

    t_s: float
    samples: tuple[EmgSample, ...]


@dataclass(frozen=True)
class Transition:
    """The controller changed state (or handled an event) at ``t_s``."""

    t_s: float
    event: str
    from_state: ControllerState
    to_state: ControllerState
    actions: tuple[str, ...] = ()


@dataclass(frozen=True)
class ReferenceReady:
    """The perception worker finished an attempt's reference: D0, the cloud and the grasps.

    Attributes:
        t_s: when the loop received it; ``compute_ms`` the worker's time.
        attempt: the attempt it belongs to.
        reference: the pipeline's :class:`~byogg.pipeline.Reference` (grasps in the world = F0 camera).
    """

    t_s: float
    attempt: int
    reference: Reference
    compute_ms: float


@dataclass(frozen=True)
class CommandSent:
    """A command the hand driver accepted.

    Attributes:
        t_s: when it was sent.
        op: ``send`` (wrist), ``close_fingers`` or ``go_home``.
        command: the wrist command (``send``), None otherwise; ``fingers_cmd`` / ``thumb`` for ``close_fingers``.
        capture_s: capture time of the frame that led to it (None for timer-driven commands), so
            ``t_s - capture_s`` is the capture-to-command latency.
    """

    t_s: float
    op: str
    command: HandCommand | None = None
    fingers_cmd: int | None = None
    thumb: str | None = None
    capture_s: float | None = None


@dataclass(frozen=True)
class AttemptEnded:
    """One attempt (trigger to IDLE) ended; ``result`` is in the run contract (``byogg run``'s outputs).

    Attributes:
        t_s: session time.
        attempt: its number (1, 2, ...).
        result: what the attempt produced, as a replay of its frames would.
        frames: the attempt's processed frames, F0 first (what its run outputs are written from).
    """

    t_s: float
    attempt: int
    result: RunResult
    frames: tuple[RgbFrame, ...] = field(default=())


@dataclass(frozen=True)
class SafeState:
    """The loop put the hand in the safe state (home; the controller out of the attempt: RELEASE, IDLE once the
    hand had its ``release_s`` to get home) for ``reason``.

    ``reason`` is one of ``camera_stall``, ``camera_error``, ``emg_lost``, ``emg_error``, ``worker_error``,
    ``worker_timeout``, ``hand_error``, ``command_refused``, ``signal``, ``recording_error``, ``stopped`` (the
    session's end; :data:`byogg.live.safety.REASONS` says what each means),
    with ``detail`` the one-line message; ``detected_s`` when the fault was detected, ``t_s`` when the
    hand was home.
    """

    t_s: float
    reason: str
    detail: str = ""
    detected_s: float | None = None


@dataclass(frozen=True)
class SessionEnded:
    """The session ended (after the final safe state); ``summary`` is what ``session.json`` holds."""

    t_s: float
    summary: dict[str, Any]


LiveEvent = (
    SessionStarted
    | FrameProcessed
    | EmgReceived
    | Transition
    | ReferenceReady
    | CommandSent
    | AttemptEnded
    | SafeState
    | SessionEnded
)


@runtime_checkable
class SessionObserver(Protocol):
    """Receives every event of a session (the recorder, the live view, the console status line)."""

    def handle(self, event: LiveEvent) -> None:
        """Take one event; return quickly (hand heavy work to a background thread)."""
        ...

    def close(self) -> None:
        """The session is over: finish the pending work (flush files), release resources."""
        ...
