"""A live session from its configuration: build and open everything, run the loop, tear it all down.

:func:`run_session` is the library form of ``byogg live``. In order:

1. the configuration is checked and every component built (pipeline, trigger detector, camera, EMG source,
   hand driver, observers), so a bad name or parameter fails before any device opens;
2. the camera and the EMG source open on the session clock, the hand connects and is sent home; a component
   that follows the session (:class:`ObservedComponent`, the ``sim`` ones) adds its observer;
3. SIGINT and SIGTERM (main thread only) ask the loop to stop: it puts the hand in the safe state within a
   tick, emits the end of the session, and the exit code is 130 (SIGINT) or 143 (SIGTERM); another signal
   before that is ignored, one during the teardown interrupts it (the devices still close; :func:`_signals`);
4. :meth:`byogg.live.loop.LiveLoop.run` until the session ends;
5. teardown, whatever happened: the hand driver closes (it sends the hand home first), the EMG source and the
   camera close, then the observers (the recorder writes ``session.json`` last). Each step's failure is
   logged and the others still run. The hand's first home (its start-up: 30 s) and its close (5 s) are bounded
   (a driver that hangs there is a failure, logged, and the session still ends).
"""

from __future__ import annotations

import contextlib
import logging
import signal
import threading
import time
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass, field
from typing import Any, Protocol, runtime_checkable

import byogg.live.sim  # noqa: F401  (registers the sim camera, EMG source and hand)
import byogg.live.sources  # noqa: F401  (registers the folder camera and the csv EMG source)
from byogg.control import TRIGGER, TriggerDetector
from byogg.errors import DeviceNotConnectedError
from byogg.hw.base import PROSTHESIS, Prosthesis
from byogg.hw.sources import CAMERA, EMG, CameraSource, Clock, EmgSource
from byogg.live.config import LiveConfig, live_config_table
from byogg.live.events import SessionObserver
from byogg.live.loop import LiveLoop
from byogg.live.recorder import SessionRecorder
from byogg.live.safety import EXIT_CODES, CommandLimits, DriverCalls, LoopWatchdog
from byogg.live.status import StatusLine
from byogg.live.view_rerun import RerunView
from byogg.pipeline import Pipeline

__all__ = ["ObservedComponent", "SessionOutcome", "SessionParts", "build_session", "run_session"]

logger = logging.getLogger(__name__)

_HAND_START_S = 30.0  # the hand's first home, its start-up, may take this long
_HAND_CLOSE_S = 5.0  # its close (home first) this long


@runtime_checkable
class ObservedComponent(Protocol):
    """A source or hand that follows the session's events once open (the ``sim`` components: their simulated user
    sees the selected grasp and the controller's state): its ``observer`` joins the session's observers."""

    @property
    def observer(self) -> SessionObserver | None: ...


@dataclass
class SessionParts:
    """Everything a session runs with, built and not yet opened (:func:`build_session`)."""

    config: LiveConfig
    table: dict[str, Any]
    pipeline: Pipeline
    limits: CommandLimits
    trigger: TriggerDetector
    camera: CameraSource
    emg: EmgSource
    hand: Prosthesis
    observers: list[SessionObserver] = field(default_factory=list)
    critical: list[SessionObserver] = field(default_factory=list)

    @property
    def components(self) -> dict[str, str]:
        """Component names: ``camera``, ``emg``, ``hand`` (the driver), the pipeline's stages, ``hand_model``."""
        s = self.config.live
        names = dict(self.pipeline.names)
        model = names.pop("hand", "")
        return {"camera": s.camera.name, "emg": s.emg.name, "hand": s.hand.name, **names, "hand_model": model}


@dataclass(frozen=True)
class SessionOutcome:
    """How a session ended: the exit code (0, 130/143 for a signal, 1 for a fault) and the loop's summary."""

    exit_code: int
    summary: dict[str, Any]


def build_session(
    cfg: LiveConfig, *, observers: Sequence[SessionObserver] = (), status_stream: Any = None
) -> SessionParts:
    """Build every part of a session from ``cfg`` (nothing opens yet; the recorder checks its folder).

    Args:
        cfg: the configuration.
        observers: more observers (e.g. a test's).
        status_stream: where the status line goes (default stderr).

    Raises:
        ConfigError, UnknownComponentError, MissingDependencyError: a bad configuration or a missing extra.
        InputError: the recording folder cannot be written.
    """
    cfg.require_sources()
    table = live_config_table(cfg)
    pipeline = Pipeline.from_config(cfg.run.pipeline)
    limits = CommandLimits.of_hand_model(pipeline.hand, cfg.run.pipeline.hand.name)
    trig = cfg.run.trigger
    trigger = TRIGGER.create(trig.name, **dict(trig.params))
    s = cfg.live
    camera = CAMERA.create(s.camera.name, **dict(s.camera.params))
    emg = EMG.create(s.emg.name, **dict(s.emg.params))
    hand = PROSTHESIS.create(s.hand.name, **dict(s.hand.params))
    parts = SessionParts(cfg, table, pipeline, limits, trigger, camera, emg, hand, list(observers))
    if s.record is not None:
        parts.critical.append(SessionRecorder(s.record))
    if s.view != "none":
        parts.observers.append(RerunView(s.view))
    if s.status:
        parts.observers.append(StatusLine(status_stream))
    return parts


@contextlib.contextmanager
def _signals(loop: Callable[[], LiveLoop | None]) -> Iterator[None]:
    """SIGINT/SIGTERM while the session runs ask the loop (``loop()``) to stop: it sends the hand home within a
    tick. A signal before the loop runs, or once its final safe state is reached (the teardown: a long flush of
    the recording), interrupts at once (KeyboardInterrupt); one in between is logged and ignored (the safe state
    is at most a tick away). Only the main thread can install handlers; elsewhere nothing is installed."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous: dict[int, Any] = {}

    def handler(signum: int, _frame: Any) -> None:
        name = signal.Signals(signum).name
        current = loop()
        if current is None or current.final_summary:
            raise KeyboardInterrupt(name)
        if current.stop_requested:
            logger.warning("%s: already stopping (the hand goes home within a tick)", name)
            return
        current.request_stop("signal", name, EXIT_CODES.get(name, 128 + signum))

    for sig in (signal.SIGINT, signal.SIGTERM):
        previous[sig] = signal.signal(sig, handler)
    try:
        yield
    finally:
        for sig, old in previous.items():
            signal.signal(sig, old)


def _close_hand(hand: Prosthesis, calls: DriverCalls) -> None:
    """The hand's close (it sends the hand home first), bounded by the calls' time-out; then their thread ends."""
    try:
        calls.call("close", hand.close)
    finally:
        calls.close()


def _teardown(steps: list[tuple[str, Callable[[], None], bool]]) -> None:
    """Run every step (``(what, fn, essential)``); a failing step is logged and the others still run. An interrupt
    (a signal during the teardown) skips the steps that are not essential (the observers' flush) and is raised
    after the essential ones (the devices' closes)."""
    interrupted: BaseException | None = None
    for what, fn, essential in steps:
        if interrupted is not None and not essential:
            logger.warning("live session: %s skipped (interrupted)", what)
            continue
        try:
            fn()
        except KeyboardInterrupt as exc:
            interrupted = interrupted or exc
        except Exception:  # every step runs: a failing close must not keep the hand from going home
            logger.exception("live session: %s failed", what)
    if interrupted is not None:
        raise interrupted


def run_session(
    cfg: LiveConfig,
    *,
    clock: Clock = time.monotonic,
    observers: Sequence[SessionObserver] = (),
    status_stream: Any = None,
    parts: SessionParts | None = None,
    watchdogs: Sequence[LoopWatchdog] = (),
) -> SessionOutcome:
    """Run a live session to its end (the library form of ``byogg live``).

    Args:
        cfg: the configuration.
        clock: the session clock.
        observers: more observers.
        status_stream: where the status line goes (default stderr).
        parts: the parts already built by :func:`build_session` (default: built here from ``cfg``).
        watchdogs: the loop's own watchdogs (:class:`~byogg.live.safety.LoopWatchdog`; the control node's link).

    Returns:
        The exit code and the loop's summary.

    Raises:
        ConfigError, UnknownComponentError, MissingDependencyError, InputError: a bad configuration, a missing
            extra, an unwritable recording folder (before any device opens).
        DeviceNotConnectedError: a device cannot be opened.
        Exception: a bug met by the loop, re-raised after the hand went home and everything was closed.
    """
    p = parts or build_session(cfg, observers=observers, status_stream=status_stream)
    teardown: list[tuple[str, Callable[[], None], bool]] = [
        (f"closing observer {type(o).__name__}", o.close, False) for o in (*p.critical, *p.observers)
    ]
    loop: LiveLoop | None = None
    with _signals(lambda: loop):
        try:
            p.camera.open(clock)
            teardown.insert(0, ("closing the camera", p.camera.close, True))
            p.emg.open(clock)
            teardown.insert(0, ("closing the EMG source", p.emg.close, True))
            p.hand.connect()
            # the first home is the device's start-up (a simulated rig builds its world then): a start-up's bound
            first = DriverCalls(max(_HAND_START_S, cfg.live.hand_timeout_s), name="byogg-hand-start")
            try:
                first.call("go_home", p.hand.go_home)
            except TimeoutError as exc:
                raise DeviceNotConnectedError(f"hand {cfg.live.hand.name}: {exc}") from exc
            finally:
                first.close()
            hand_calls = DriverCalls(max(_HAND_CLOSE_S, cfg.live.hand_timeout_s), name="byogg-hand-close")
            teardown.insert(0, ("closing the hand (home first)", lambda: _close_hand(p.hand, hand_calls), True))
            for comp in (p.camera, p.emg, p.hand):  # components that follow the session (one observer at most)
                obs = comp.observer if isinstance(comp, ObservedComponent) else None
                if obs is not None and all(o is not obs for o in (*p.critical, *p.observers)):
                    p.observers.append(obs)
            loop = LiveLoop(
                camera=p.camera, emg=p.emg, hand=p.hand, pipeline=p.pipeline, controller=cfg.run.controller,
                trigger=p.trigger, settings=cfg.live, observers=p.observers, critical=p.critical, clock=clock,
                pipeline_factory=lambda: Pipeline.from_config(cfg.run.pipeline), limits=p.limits,
                components=p.components, config=p.table, watchdogs=watchdogs,
            )
            code = loop.run()
            return SessionOutcome(code, loop.final_summary)
        finally:
            _teardown(teardown)
