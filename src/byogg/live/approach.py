"""An attempt's frames through the perception worker to the controller (the live loop's approach side).

:class:`ApproachMixin` is the part of :class:`byogg.live.loop.LiveLoop` that runs an attempt: the trigger's
``RequestGrasps`` opens an :class:`Attempt`; F0 goes to the worker as the reference job and every later frame
of the approach as a step job, in order; the finished jobs go, in the same order, through the replay's own
bookkeeping (:class:`byogg.run.attempt.AttemptLog`) to the controller; ``StopOdometry`` ends the frames'
way to the worker (the queued ones are dropped and reported untracked); ``RunEnded`` emits the attempt's
:class:`~byogg.live.events.AttemptEnded` with its run result. The mixin uses the loop's controller
(``ctl``), guard, worker, settings, clock, event and fault methods; it has no state of its own but
``attempt`` and the counters.
"""

from __future__ import annotations

import logging
from collections import deque
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from byogg.control import Action, Controller, Outcome, RequestGrasps, RunEnded, StopOdometry
from byogg.errors import ByoggError
from byogg.live.events import AttemptEnded, ReferenceReady
from byogg.live.worker import JobResult
from byogg.pipeline import Reference
from byogg.run.attempt import ApproachStep, AttemptLog, transitions_table
from byogg.types import RgbFrame

if TYPE_CHECKING:  # the loop's attributes the mixin uses (the loop defines them)
    from collections.abc import Callable

    from byogg.hw.sources import CameraSource, Clock
    from byogg.live.config import LiveSettings
    from byogg.live.events import LiveEvent
    from byogg.live.safety import HandGuard
    from byogg.live.worker import PerceptionWorker

__all__ = ["ApproachMixin", "Attempt"]

logger = logging.getLogger(__name__)


@dataclass
class Attempt:
    """One attempt in progress: the replay's bookkeeping plus the frames waiting for the worker."""

    number: int
    log: AttemptLog
    transitions_from: int
    hand_log_from: int
    want_f0: bool = True  # the trigger came: the next frame taken is F0
    tracking: bool = True  # frames go to the worker (until StopOdometry)
    fifo: deque[tuple[RgbFrame, float]] = field(default_factory=deque)  # (frame, received_s) at the worker
    frames: list[RgbFrame] = field(default_factory=list)  # processed by the pipeline, F0 first


class ApproachMixin:
    """The attempt side of the live loop (mixed into :class:`byogg.live.loop.LiveLoop`)."""

    if TYPE_CHECKING:
        attempt: Attempt | None
        attempts_started: int
        attempts_ended: int
        error: BaseException | None
        ctl: Controller
        guard: HandGuard
        camera: CameraSource
        settings: LiveSettings
        clock: Clock
        _skipped: int
        _names: dict[str, str]
        _search_every: int

        def _worker(self) -> PerceptionWorker: ...
        def _emit(self, event: LiveEvent) -> None: ...
        def _emit_transitions(self) -> None: ...
        def _guarded(self, fn: Callable[..., Any], *args: Any) -> Any: ...
        def _fault(self, reason: str, detail: str, detected_s: float, *, end: bool) -> None: ...
        def _report(self, frame: RgbFrame, received_s: float, att: Attempt | None, step: ApproachStep | None = None,
                    T_world_cam: Any = None) -> None: ...

    def _submit_reference(self, att: Attempt, frame: RgbFrame, received_s: float) -> None:
        """The trigger came: ``frame`` is F0 (the reference job); the frames after it are approach frames."""
        att.want_f0 = False
        att.log.trig_idx = frame.index
        att.fifo.append((frame, received_s))
        att.frames.append(frame)
        self._worker().submit("reference", frame)

    def _to_worker(self, att: Attempt, frame: RgbFrame, received_s: float) -> None:
        if not att.tracking:  # the approach ended meanwhile: after the frames that waited for the worker
            self._flush_untracked()
            self._report(frame, received_s, att)
            return
        if len(att.fifo) >= self.settings.max_pending_frames:
            self._skipped += 1
            if self._skipped == 1 or self._skipped % 100 == 0:
                logger.warning("the odometry falls behind the camera: %d approach frames dropped so far "
                               "(max_pending_frames = %d)", self._skipped, self.settings.max_pending_frames)
            return
        att.fifo.append((frame, received_s))
        self._worker().submit("step", frame)

    def _apply_results(self) -> None:
        worker = self._worker()
        for res in worker.poll():
            att = self.attempt
            if att is None or res.job.generation != worker.generation or not att.fifo:
                continue  # stale: the approach ended after the job was given
            frame, received_s = att.fifo.popleft()
            if res.job.frame is not frame:  # the worker runs the jobs in order: a bug otherwise
                raise RuntimeError(f"perception worker: result for frame {res.job.frame.index}, "
                                   f"expected frame {frame.index}")
            if res.skipped:  # the worker caught up without it: dropped, counted, not reported
                self._skipped += 1
                continue
            if res.error is not None:
                self._worker_failed(res)
                return
            now = float(self.clock())
            if res.job.kind == "reference":
                self._reference_ready(att, res.value, received_s, now, res)
            else:
                self._step_ready(att, res.value, received_s, now)
            self._flush_untracked()

    def _reference_ready(self, att: Attempt, ref: Reference, received_s: float, now: float, res: JobResult) -> None:
        self._emit(ReferenceReady(t_s=now, attempt=att.number, reference=ref,
                                  compute_ms=1e3 * (res.finished_s - res.started_s)))
        self._guarded(att.log.start, self.ctl, now, ref)
        self._report(ref.frame, received_s, att, T_world_cam=np.eye(4))

    def _step_ready(self, att: Attempt, step: ApproachStep, received_s: float, now: float) -> None:
        att.frames.append(step.frame)
        if step.reference is not None:
            ref = step.reference
            self._emit(ReferenceReady(t_s=now, attempt=att.number, reference=ref,
                                      compute_ms=float(sum(ref.timings_ms.values()))))
        self.guard.capture_s = step.frame.timestamp_s  # the command this frame leads to carries its capture time
        try:
            self._guarded(att.log.apply, self.ctl, now, step)
        finally:
            self.guard.capture_s = None
        self._report(step.frame, received_s, att, step)

    def _worker_failed(self, res: JobResult) -> None:
        exc = res.error
        assert exc is not None
        bug = not isinstance(exc, ByoggError)
        if bug and self.error is None:
            self.error = exc
        logger.error("perception worker: the %s job of frame %d failed: %s: %s", res.job.kind, res.job.frame.index,
                     type(exc).__name__, exc, exc_info=exc if bug else None)
        self._fault("worker_error", f"{res.job.kind} job, frame {res.job.frame.index}: {type(exc).__name__}: {exc}",
                    res.finished_s, end=bug)

    def _on_action(self, action: Action) -> None:
        self._emit_transitions()
        if isinstance(action, RequestGrasps):
            self.attempts_started += 1
            self.attempt = Attempt(self.attempts_started, AttemptLog(self._search_every),
                                    transitions_from=max(0, len(self.ctl.transitions) - 1),
                                    hand_log_from=len(self.guard.log))
            logger.info("attempt %d: triggered", self.attempts_started)
        elif isinstance(action, StopOdometry):
            self._stop_tracking()
        elif isinstance(action, RunEnded):
            self._attempt_ended(action.status)

    def _stop_tracking(self) -> None:
        """The approach is over: the worker's queued jobs are dropped (their frames are reported untracked by
        :meth:`_flush_untracked`, after the frame being handled)."""
        att = self.attempt
        if att is None or not att.tracking:
            return
        att.tracking, att.want_f0 = False, False
        if self.worker is not None:
            self.worker.cancel()

    def _flush_untracked(self) -> None:
        """Once the approach is over, the frames still waiting for the worker are reported untracked, in order;
        a frame taken later is reported after them (every frame once, in the order taken)."""
        att = self.attempt
        if att is None or att.tracking:
            return
        while att.fifo:
            frame, received_s = att.fifo.popleft()
            self._report(frame, received_s, att)

    def _attempt_ended(self, outcome: Outcome) -> None:
        att = self.attempt
        if att is None:
            return
        self._stop_tracking()
        self._flush_untracked()
        self.attempt = None
        self.attempts_ended += 1
        # no reference (its job failed, a fault came first): the controller's outcome, not "not_triggered"
        status = att.log.status(outcome) if att.log.reference is not None else str(outcome)
        result = att.log.result(
            status=status,
            components=dict(self._names),
            first_frame=att.frames[0] if att.frames else None,
            hand_log=self.guard.log[att.hand_log_from:],
            transitions=transitions_table(self.ctl.transitions[att.transitions_from:]),
            n_frames=len(att.frames),
        )
        logger.info("attempt %d: %s", att.number, status)
        self._emit(AttemptEnded(t_s=float(self.clock()), attempt=att.number, result=result, frames=tuple(att.frames)))
