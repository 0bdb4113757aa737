"""The real-time loop of ``byogg live``: camera and EMG in, hand commands out, at camera rate.

One tick (``docs/live.md`` has the timing and every fault's handling):

1. send a hand command that waited for its slot (``command_hz``);
2. ``camera.read(timeout)``: the newest frame (the source drops and counts older ones);
3. ``emg.read()``: every sample since the last tick;
4. the watchdogs: no frame for ``camera_stall_s``, no sample for ``emg_lost_s``, then the session's own
   (:class:`~byogg.live.safety.LoopWatchdog`: the control node's link to its perception node);
5. the EMG samples up to the frame's capture time go to the controller's trigger detector (a replay feeds
   the samples up to each frame's time the same way, so the reference frame F0 is the first frame captured
   at or after the trigger);
6. the frame: at the trigger it is F0 and goes to the perception worker as the reference job; during the
   approach it goes to the worker as a step job; otherwise it is only reported;
7. the worker's finished jobs, in frame order, go to the controller (:class:`byogg.run.attempt.AttemptLog`,
   the replay's own bookkeeping): the grasps, one tracking event per frame, the distance trigger with the
   mapped command (sent with the capture time of its frame);
8. the controller's timers (fingers close, hold, home);
9. faults: a worker job over ``worker_timeout_s``, a hand driver failure, a refused command;
10. the stop conditions (``max_attempts``, ``duration_s``, the end of a recorded camera).

A fault puts the hand in the safe state in the tick that detects it (:mod:`byogg.live.safety`). Every event
goes to every observer (:mod:`byogg.live.events`); an observer that raises is logged and dropped, except a
*critical* one (the recorder): its failure is the fault ``recording_error``, which ends the session.
"""

from __future__ import annotations

import logging
import time
from array import array
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from byogg.control import (
    Controller,
    ControllerConfig,
    Outcome,
    TriggerDetector,
)
from byogg.errors import ByoggError, ConfigError
from byogg.hw.base import Prosthesis
from byogg.hw.sources import CameraSource, Clock, EmgSample, EmgSource
from byogg.live.align import EmgAligner
from byogg.live.approach import ApproachMixin, Attempt
from byogg.live.broadcast import Broadcaster, frame_event
from byogg.live.config import LiveSettings
from byogg.live.events import (
    CommandSent,
    EmgReceived,
    LiveEvent,
    SafeState,
    SessionEnded,
    SessionObserver,
    SessionStarted,
    Transition,
)
from byogg.live.safety import CommandLimits, Exhaustible, HandGuard, LoopWatchdog, Watchdog
from byogg.live.session_summary import SessionSummary, percentiles_ms
from byogg.live.worker import PerceptionWorker
from byogg.pipeline import Pipeline
from byogg.run.attempt import ApproachStep
from byogg.types import ControllerState, RgbFrame

__all__ = ["LiveLoop"]

logger = logging.getLogger(__name__)

S = ControllerState

_FIRST_DATA_S = 5.0  # a source's first frame or sample may take this long (a device's start-up)

class LiveLoop(ApproachMixin):
    """The control loop of one live session (the sources opened, the hand connected by the caller).

    Args:
        camera, emg: the opened sources (on ``clock``).
        hand: the connected hand driver.
        pipeline: the perception pipeline (the worker owns it).
        controller: the controller's timers and budgets.
        trigger: the EMG start-trigger detector.
        settings: the ``[live]`` table (rates, watchdog times, stop conditions).
        observers: receive every event (an observer that raises is logged and dropped).
        critical: observers whose failure is a fault (``recording_error``: the session ends).
        clock: the session clock (the sources' clock).
        pipeline_factory: a new pipeline, when a worker overran its time-out (None: such a time-out ends
            the session).
        limits: the command ranges (default: the pipeline's hand model's).
        components: component names for :class:`SessionStarted`; ``config`` the resolved configuration.
        sleep: waits on the session clock (a test clock's own); used when a source returns at once.
        watchdogs: checked every tick in their states (:class:`~byogg.live.safety.LoopWatchdog`); a trip is the
            safe state with the watchdog's reason, and the session goes on.

    Raises:
        ConfigError: the hand model reports no command limits and none are given, or a watchdog is not a
            :class:`~byogg.live.safety.LoopWatchdog`.
    """

    def __init__(
        self,
        *,
        camera: CameraSource,
        emg: EmgSource,
        hand: Prosthesis,
        pipeline: Pipeline,
        controller: ControllerConfig,
        trigger: TriggerDetector,
        settings: LiveSettings,
        observers: Sequence[SessionObserver] = (),
        critical: Sequence[SessionObserver] = (),
        clock: Clock = time.monotonic,
        pipeline_factory: Callable[[], Pipeline] | None = None,
        limits: CommandLimits | None = None,
        components: dict[str, str] | None = None,
        config: dict[str, Any] | None = None,
        sleep: Callable[[float], None] = time.sleep,
        watchdogs: Sequence[LoopWatchdog] = (),
    ) -> None:
        for wd in watchdogs:
            if not isinstance(wd, LoopWatchdog):
                raise ConfigError(f"watchdogs: expected objects with reason, states and check(now_s), "
                                  f"got {type(wd).__name__}")
        self.watchdogs = tuple(watchdogs)
        self.camera, self.emg, self.settings = camera, emg, settings
        self._pipeline = pipeline  # the first worker's; a new worker builds its own (the same config)
        self._names, self._search_every = dict(pipeline.names), pipeline.search_every_frames
        self.clock, self.sleep, self.pipeline_factory, self.detector = clock, sleep, pipeline_factory, trigger
        self.components, self.config = dict(components or {}), dict(config or {})
        self.broadcast = Broadcaster(observers, critical)
        limits = limits or CommandLimits.of_hand_model(pipeline.hand, pipeline.names.get("hand", ""))
        self.guard = HandGuard(hand, limits, clock, self._on_command, command_hz=settings.command_hz,
                               call_timeout_s=settings.hand_timeout_s, sleep=None if sleep is time.sleep else sleep)
        self.ctl = Controller(self.guard, controller, trigger=trigger, on_action=self._on_action)
        self.worker: PerceptionWorker | None = None
        self.attempt: Attempt | None = None
        self.attempts_started = self.attempts_ended = 0
        self.error: BaseException | None = None  # a bug met by the loop (re-raised by run after the safe state)
        self.exit_code = 0
        self.final_summary: dict[str, Any] = {}  # the loop's summary, once finished
        self.t0_s = 0.0
        self._end: tuple[str, str, float] | None = None  # (reason, detail, detected_s): the session ends
        self._closing: str | None = None  # no new attempt (duration, max_attempts, the camera's end)
        self._stop_request: tuple[str, str, float, int] | None = None  # set by a signal handler
        self._align = EmgAligner(settings.emg_wait_s)  # EMG samples, and frames waiting for theirs
        self._latest_capture_s = -np.inf
        self._frame_seen = False
        self._tr_seen = 0
        self._skipped = 0
        self._out_of_order = 0  # frames left out because they were not captured after the previous one
        self._wrong_sized = 0  # frames left out because their size is not the camera's
        self._size_wh = tuple(camera.intrinsics.size_wh)
        self._tick_ms = array("d")  # every tick's time, 8 bytes each
        self._hand_fault_handled = False
        self._camera_wd = self._emg_wd = Watchdog(0.0, t0_s=0.0)

    # -- the session ---------------------------------------------------------------------------------
    def start(self) -> None:
        """Start the worker and the watchdogs; emit :class:`SessionStarted`."""
        self.t0_s = t = float(self.clock())
        self._camera_wd = Watchdog(self.settings.camera_stall_s, t0_s=t, first_limit_s=_FIRST_DATA_S)
        self._emg_wd = Watchdog(self.settings.emg_lost_s, t0_s=t, first_limit_s=_FIRST_DATA_S)
        self.worker = PerceptionWorker(self._pipeline, self.clock, max_lag_frames=self.settings.max_lag_frames)
        K = self.camera.intrinsics
        self._emit(SessionStarted(t_s=t, components=self.components, config=self.config,
                                  intrinsics_K_px=np.array(K.K_px), size_wh=K.size_wh, fps=float(self.camera.fps)))

    def run(self) -> int:
        """:meth:`start`, tick until the session ends, :meth:`finish`; returns the exit code.

        Raises:
            Exception: a bug met in the loop or the worker, re-raised after the final safe state.
        """
        self.start()
        try:
            while self.tick():
                pass
        except BaseException as exc:  # noqa: BLE001  (the hand goes home first, then it propagates)
            if self.error is None:
                self.error = exc
        finally:
            self.finish()
        if self.error is not None:
            raise self.error
        return self.exit_code

    @property
    def stop_requested(self) -> bool:
        """A stop was asked (:meth:`request_stop`)."""
        return self._stop_request is not None

    def request_stop(self, reason: str, detail: str, exit_code: int) -> None:
        """Ask the loop to end (safe from a signal handler: it only records the request)."""
        if self._stop_request is None:
            self._stop_request = (reason, detail, float(self.clock()), exit_code)

    def finish(self) -> dict[str, Any]:
        """The final safe state (hand home; an attempt in progress ends aborted), :class:`SessionEnded`;
        returns the loop's summary."""
        now = float(self.clock())
        if self._stop_request is not None:
            reason, detail, detected, self.exit_code = self._stop_request
        elif self._end is not None:
            reason, detail, detected = self._end
        elif self.error is not None:
            reason, detail, detected = "stopped", f"{type(self.error).__name__}: {self.error}", now
        else:
            reason, detail, detected = "stopped", "the loop ended", now
        if self.error is not None and self.exit_code == 0:
            self.exit_code = 1
        try:
            self._safe_state(reason, detail, detected, final=True)
        finally:
            self.guard.calls.close()
            if self.worker is not None:
                self.worker.stop(timeout_s=1.0)
        self.final_summary = summary = self._loop_summary(reason, detail)
        self._emit(SessionEnded(t_s=float(self.clock()), summary=summary))
        return summary

    # -- one tick ------------------------------------------------------------------------------------
    def tick(self) -> bool:
        """One pass of the loop; False when the session is to end."""
        if self._stop_request is not None or self._end is not None:
            return False
        self._guarded(self.guard.flush)
        self._await_results()
        frame = self._read_camera()
        if self._stop_request is not None:  # a signal during the read (its longest wait): the safe state now
            return False
        if frame is not None and frame.size_wh != self._size_wh:
            frame = self._wrong_size(frame)
        if frame is not None and not frame.timestamp_s > self._latest_capture_s:
            frame = self._not_after(frame)
        t_work = time.perf_counter()
        now = float(self.clock())
        samples = self._read_emg(now)
        self._watchdogs(frame, samples, now)
        self._check_watchdogs(now)
        self._take(frame, now)
        self._apply_results()
        self._check_worker()
        self._guarded(self.ctl.tick, float(self.clock()))
        self._check_hand()
        self._check_stop()
        self._tick_ms.append(1e3 * (time.perf_counter() - t_work))
        return self._stop_request is None and self._end is None

    def _await_results(self) -> None:
        """While the worker has work, wait for its next result until the next frame is due (never later), and
        apply it: a command does not wait for a camera read (a render, for the sim camera)."""
        worker = self._worker()
        if not worker.pending:
            return
        period = 1.0 / (float(self.camera.fps) if self.camera.fps and self.camera.fps > 0 else 30.0)
        # the next frame's capture time (its reading takes time: a due time from the last frame's receipt would
        # drift later tick by tick, and a camera that keeps only the newest frame would drop one)
        due = (self._latest_capture_s if self._frame_seen else self._camera_wd.last_s) + period
        if worker.wait_result(min(period, max(0.0, due - float(self.clock())))):
            self._apply_results()
            self._check_hand()

    def _read_camera(self) -> RgbFrame | None:
        timeout = self._read_timeout()
        t_before = float(self.clock())
        try:
            frame = self.camera.read(timeout)
        except Exception as exc:  # a ByoggError: the source cannot go on; anything else: a bug
            self._source_failed("camera_error", exc)
            return None
        if frame is None:  # a source that returns at once (at its end) must not make the loop spin
            rest = timeout - (float(self.clock()) - t_before)
            if rest > 0.5 * timeout:
                self.sleep(rest)
        return frame

    def _not_after(self, frame: RgbFrame) -> None:
        """A frame captured no later than one taken before (a camera's clock mapping, a repeated render) is left
        out, counted as dropped: the frames taken (and recorded) have strictly increasing capture times."""
        self._out_of_order += 1
        if self._out_of_order == 1 or self._out_of_order % 100 == 0:
            logger.warning("camera: frame %d captured at %.6f s, not after the previous frame (%.6f s): left out "
                           "(%d so far)", frame.index, frame.timestamp_s, self._latest_capture_s, self._out_of_order)

    def _wrong_size(self, frame: RgbFrame) -> None:
        """A frame whose size is not the camera's (its intrinsics say another) is left out and counted: the
        pipeline, the odometry's reference and the recording assume the camera's size. Frames that keep coming
        the wrong size are a camera stall (``camera_stall_s``)."""
        self._wrong_sized += 1
        if self._wrong_sized == 1 or self._wrong_sized % 100 == 0:
            logger.warning("camera: frame %d is %dx%d, the camera's size is %dx%d: left out (%d so far)", frame.index,
                           *frame.size_wh, *self._size_wh, self._wrong_sized)

    def _read_emg(self, now: float) -> list[EmgSample]:
        try:
            samples = self._align.plausible(self.emg.read(), now)
        except Exception as exc:
            self._source_failed("emg_error", exc)
            return []
        if samples:
            self._emit(EmgReceived(t_s=now, samples=tuple(samples)))
            self._align.add(samples)
        return samples

    def _source_failed(self, reason: str, exc: Exception) -> None:
        if not isinstance(exc, ByoggError) and self.error is None:
            self.error = exc
        self._fault(reason, f"{type(exc).__name__}: {exc}", float(self.clock()), end=True)

    def _read_timeout(self) -> float:
        fps = float(self.camera.fps) if self.camera.fps and self.camera.fps > 0 else 30.0
        timeout = min(2.0 / fps, self.settings.camera_stall_s / 4.0, 0.1)
        if (self.worker is not None and self.worker.pending) or self.guard.waiting or self._align.waiting:
            timeout = min(timeout, 0.005)  # results, waiting commands and frames are picked up within 5 ms
        deadline = self.ctl.snapshot.deadline_s
        if deadline is not None:
            timeout = min(timeout, max(0.0, deadline - float(self.clock())))
        return timeout

    def _watchdogs(self, frame: RgbFrame | None, samples: list[EmgSample], now: float) -> None:
        if frame is not None:
            self._frame_seen = True
            self._latest_capture_s = max(self._latest_capture_s, frame.timestamp_s)
            if self._camera_wd.feed(now):
                logger.warning("camera: frames again; control resumes")
        elif isinstance(self.camera, Exhaustible) and self.camera.exhausted:
            self._camera_wd.feed(now)
            self._camera_ended()
        elif self._camera_wd.check(now):
            self._fault("camera_stall", f"no frame for {now - self._camera_wd.last_s:.3f} s "
                        f"(camera_stall_s = {self.settings.camera_stall_s})", now, end=False)
        if samples:
            if self._emg_wd.feed(now):
                logger.warning("EMG: samples again; triggers resume")
        elif isinstance(self.emg, Exhaustible) and self.emg.exhausted:
            self._emg_wd.feed(now)
        elif self._emg_wd.check(now):
            self._fault("emg_lost", f"no EMG sample for {now - self._emg_wd.last_s:.3f} s "
                        f"(emg_lost_s = {self.settings.emg_lost_s})", now, end=False)

    def _check_watchdogs(self, now: float) -> None:
        """The session's watchdogs, each in its states; the first that trips is the safe state (then none other
        is in its states: the controller is out of the attempt)."""
        for wd in self.watchdogs:
            if self.ctl.state not in wd.states:
                continue
            try:
                detail = wd.check(now)
            except Exception as exc:  # a watchdog that fails is a bug: the safe state, then it propagates
                if self.error is None:
                    self.error = exc
                self._fault(wd.reason, f"the watchdog failed: {type(exc).__name__}: {exc}", now, end=True)
                return
            if detail is not None:
                self._fault(wd.reason, detail, now, end=False)
                return

    def _camera_ended(self) -> None:
        """A recorded camera came to its end: no new attempt; an approach without frames cannot go on."""
        if self._closing is None:
            logger.info("camera: the recording ended; the session ends once IDLE")
            self._closing = "the camera's recording ended"
        if self.ctl.state is S.APPROACH and self.worker is not None and not self.worker.pending:
            outcome = Outcome.NO_GRASPS if self.attempt and self.attempt.log.awaiting_grasps else Outcome.NOT_REACHED
            self._guarded(self.ctl.abort, float(self.clock()), outcome)

    def _triggers_blocked(self) -> bool:
        s = self.settings
        return bool(
            self._camera_wd.tripped
            or self._emg_wd.tripped
            or not self._frame_seen
            or self._closing is not None
            or (s.max_attempts is not None and self.attempts_started >= s.max_attempts)
        )

    def _feed_samples(self, up_to_s: float) -> None:
        """The buffered EMG samples captured up to ``up_to_s``, in order, to the controller's trigger detector."""
        for s in self._align.samples_up_to(up_to_s):
            if self._triggers_blocked() and self.ctl.state is S.IDLE:
                self.detector.update(s.t_s, s.open, s.close)  # the detector sees every sample (refractory)
            else:
                self._guarded(self.ctl.update_emg, s.t_s, s.open, s.close)

    def _take(self, frame: RgbFrame | None, now: float) -> None:
        """The new frame to the worker (approach) or to the frames waiting for their EMG samples (otherwise);
        then the waiting frames whose samples are in (or that waited ``emg_wait_s``), each after its samples,
        so that a trigger makes the first frame captured at or after it F0 (a replay's rule)."""
        att = self.attempt
        if frame is not None:
            if att is not None and att.tracking and not att.want_f0:
                self._feed_samples(frame.timestamp_s)  # triggers are ignored while approaching
                self._to_worker(att, frame, now)
                return
            self._align.hold(frame, frame.timestamp_s, received_s=now)
        emg_done = self._emg_wd.tripped or (isinstance(self.emg, Exhaustible) and self.emg.exhausted)
        for f, received_s in self._align.ready(now, emg_done=emg_done):
            self._feed_samples(f.timestamp_s)
            att = self.attempt
            if att is not None and att.want_f0:  # the trigger came: F0, and those after it approach frames
                self._submit_reference(att, f, received_s)
            elif att is not None and att.tracking:
                self._to_worker(att, f, received_s)
            else:
                self._flush_untracked()  # an approach given up outside a result (a timer): its frames first
                self._report(f, received_s, att)
        att = self.attempt
        if att is not None and att.tracking and not att.want_f0:
            for f, received_s in self._align.take_all():
                self._feed_samples(f.timestamp_s)
                self._to_worker(att, f, received_s)
        if not self._align.waiting:  # no frame for a while: the detector still sees the samples (refractory)
            self._feed_samples(now - self.settings.camera_stall_s)

    def _worker(self) -> PerceptionWorker:
        assert self.worker is not None, "LiveLoop.start() first"
        return self.worker

    def _report(self, frame: RgbFrame, received_s: float, att: Attempt | None, step: ApproachStep | None = None,
                T_world_cam: Any = None) -> None:
        self._emit(frame_event(frame, received_s=received_s, processed_s=float(self.clock()), state=self.ctl.state,
                               attempt=att.number if att is not None else None, step=step, T_world_cam=T_world_cam,
                               dropped_total=int(self.camera.dropped) + self._skipped + self._out_of_order
                               + self._wrong_sized))

    # -- the worker's results --------------------------------------------------------------------
    def _check_worker(self) -> None:
        worker = self._worker()
        now = float(self.clock())
        if worker.failed is not None and self._end is None:
            self._fault("worker_error", f"a new pipeline could not be built: {worker.failed}", now, end=True)
            return
        busy = worker.busy_s(now)
        if busy <= self.settings.worker_timeout_s:
            return
        job = worker.current
        what = f"{job.kind} job, frame {job.frame.index}" if job is not None else "a job"
        detail = f"{what} ran {busy:.3f} s (worker_timeout_s = {self.settings.worker_timeout_s})"
        if self.pipeline_factory is None:
            self._fault("worker_timeout", detail, now, end=True)
            return
        self._fault("worker_timeout", detail, now, end=False)
        worker.abandon()  # a new worker builds a new pipeline on its own thread (the loop goes on meanwhile)
        self.worker = PerceptionWorker(self.pipeline_factory, self.clock, max_lag_frames=self.settings.max_lag_frames)
        logger.warning("perception worker: abandoned after its time-out; a new worker with a new pipeline")

    @property
    def pipeline(self) -> Pipeline:
        """The current worker's pipeline (while a new worker builds its own: the previous one)."""
        p = self.worker.pipeline if self.worker is not None else None
        return p if p is not None else self._pipeline

    # -- the controller's actions ----------------------------------------------------------------
    def _on_command(self, event: CommandSent) -> None:
        self._emit_transitions()
        self._emit(event)

    def _emit_transitions(self) -> None:
        trs = self.ctl.transitions
        while self._tr_seen < len(trs):
            tr = trs[self._tr_seen]
            self._tr_seen += 1
            self._emit(Transition(t_s=tr.t_s, event=tr.event.value, from_state=tr.from_state, to_state=tr.to_state,
                                  actions=tuple(type(a).__name__ for a in tr.actions)))

    def _guarded(self, fn: Callable[..., Any], *args: Any) -> Any:
        """Call the controller (or the guard); the hand driver's failures are the guard's to report."""
        try:
            return fn(*args)
        except ByoggError as exc:  # the guard raised outside the controller (flush, go_home): recorded there
            if self.guard.fault is None and self.guard.refused is None:
                raise
            logger.debug("hand guard: %s", exc)
            return None
        finally:
            self._emit_transitions()

    # -- faults and the safe state ---------------------------------------------------------------
    def _check_hand(self) -> None:
        now = float(self.clock())
        if self.guard.fault is not None and not self._hand_fault_handled:
            self._hand_fault_handled = True
            exc = self.guard.fault
            self._fault("hand_error", f"{type(exc).__name__}: {exc}", now, end=True)
        if self.guard.refused is not None:
            why, self.guard.refused = self.guard.refused, None
            self._fault("command_refused", why, now, end=False)

    def _check_stop(self) -> None:
        if self._end is not None:
            return
        s, now = self.settings, float(self.clock())
        if s.duration_s is not None and now - self.t0_s >= s.duration_s and self._closing is None:
            self._closing = f"duration_s = {s.duration_s} reached"
        if s.max_attempts is not None and self.attempts_ended >= s.max_attempts and self._closing is None:
            self._closing = f"max_attempts = {s.max_attempts} reached"
        if self._closing is not None and self.ctl.state is S.IDLE and self.attempt is None:
            self._end = ("stopped", self._closing, now)

    def _fault(self, reason: str, detail: str, detected_s: float, *, end: bool) -> None:
        """The safe state for ``reason``; ``end``: the session ends after it."""
        (logger.error if end else logger.warning)("safe state (%s): %s", reason, detail)
        self._safe_state(reason, detail, detected_s)
        if end and self._end is None:
            self._end = (reason, detail, detected_s)
            self.exit_code = 1

    def _safe_state(self, reason: str, detail: str, detected_s: float, *, final: bool = False) -> None:
        """Hand home, the controller out of the attempt, :class:`SafeState` emitted."""
        now = float(self.clock())
        if self.ctl.state is not S.RELEASE:
            self._guarded(self.ctl.abort, now, Outcome.ABORTED)  # APPROACH/GRASPING -> RELEASE; IDLE: GoHome
        if self.guard.fault is not None:
            self.guard.home_once()
        elif not self._last_command_home():
            self._guarded(self.guard.go_home)
        if final and self.attempt is not None:  # the session ends: the attempt ends now, aborted
            deadline = self.ctl.snapshot.deadline_s
            self._guarded(self.ctl.tick, max(now, deadline if deadline is not None else now))
        self._flush_untracked()
        self._emit(SafeState(t_s=float(self.clock()), reason=reason, detail=detail, detected_s=detected_s))

    def _last_command_home(self) -> bool:
        done = [e for e in self.guard.log[-1:] if not e["refused"]]
        return bool(done) and done[0]["op"] == "go_home"

    # -- observers -------------------------------------------------------------------------------
    @property
    def observers(self) -> list[SessionObserver]:
        return self.broadcast.observers

    @property
    def summary(self) -> SessionSummary:
        return self.broadcast.summary

    def _emit(self, event: LiveEvent) -> None:
        failure = self.broadcast.emit(event)
        if failure is None:
            return
        if isinstance(event, (SafeState, SessionEnded)):  # the hand was just sent home: the session ends
            if self._end is None:
                self._end = ("recording_error", failure, float(self.clock()))
                self.exit_code = 1
        else:
            self._fault("recording_error", failure, float(self.clock()), end=True)

    def _loop_summary(self, reason: str, detail: str) -> dict[str, Any]:
        out = self.summary.result()
        out.update({
            "ended": True,  # the summary SessionEnded carries (session.json): the session's, complete
            "tick_ms": percentiles_ms(self._tick_ms),
            "frames_skipped": self._skipped,
            "frames_out_of_order": self._out_of_order,
            "frames_wrong_size": self._wrong_sized,
            "emg_samples_rejected": self._align.rejected,
            "emg_samples_out_of_order": self._align.out_of_order,
            "attempts_started": self.attempts_started,
            "end": {"reason": reason, "detail": detail, "exit_code": self.exit_code},
        })
        return out
