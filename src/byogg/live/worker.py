"""The perception worker: the pipeline's work of an attempt, off the control loop's thread.

The loop hands it jobs in frame order: one *reference* job at the trigger (``Pipeline.reset`` then
``Pipeline.on_trigger(F0)``: depth D0, the cloud, the grasps, the odometry started at F0), then one *step*
job per approach frame (:func:`byogg.run.attempt.approach_step`: odometry, selection, a search for a later
reference while F0 gave no grasp, the mapping when the distance trigger fires). Jobs run one at a time, in
the order given, on the worker's one thread, so the pipeline sees exactly the calls a replay of the same
frames makes; frames that come while D0 and the grasps are computed wait in the queue, and the odometry
catches up on them from F0 as soon as the reference is ready.

When the worker falls behind (more than ``max_lag_frames`` step jobs wait behind the one it takes, e.g. after a
slow reference), it tracks every second waiting frame until it is within the bound: a skipped job's result says
so (:attr:`JobResult.skipped`), and the loop drops its frame (counted, not reported: a replay of what the loop
reports sees the frames the pipeline saw). The reference job is never skipped, nor the newest frame.

The loop never waits for the worker: it polls the results (:meth:`PerceptionWorker.poll`) every tick and
watches how long the current job has run (:meth:`PerceptionWorker.busy_s`). :meth:`PerceptionWorker.cancel`
drops the queued jobs and makes every later result of the jobs before it stale (a new *generation*); a job
that overran its time-out cannot be stopped (Python threads cannot be killed), so the loop
:meth:`abandons <PerceptionWorker.abandon>` the worker and starts a new one with a new pipeline.
"""

from __future__ import annotations

import logging
import queue
import threading
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from byogg.hw.sources import Clock
from byogg.pipeline import Pipeline
from byogg.run.attempt import approach_step
from byogg.types import RgbFrame

__all__ = ["Job", "JobResult", "PerceptionWorker"]

logger = logging.getLogger(__name__)


@dataclass(frozen=True)
class Job:
    """One piece of pipeline work: ``kind`` is ``"reference"`` (F0) or ``"step"`` (an approach frame)."""

    kind: str
    frame: RgbFrame
    generation: int


@dataclass(frozen=True)
class JobResult:
    """A finished job: ``value`` is the :class:`~byogg.pipeline.Reference` or the
    :class:`~byogg.run.attempt.ApproachStep`, ``error`` the exception it raised (then ``value`` is None);
    ``started_s``/``finished_s`` on the session clock; ``skipped``: a step job left out to catch up (no value)."""

    job: Job
    value: Any
    error: BaseException | None
    started_s: float
    finished_s: float
    skipped: bool = False


_STOP = object()


class PerceptionWorker:
    """One thread that runs a pipeline's jobs in order.

    Args:
        pipeline: the pipeline it owns (nobody else calls it while the worker lives), or a function that builds
            one, called on the worker's thread before its first job (a failure is :attr:`failed`).
        clock: the session clock (job start and end times).
        max_lag_frames: step jobs allowed to wait behind the current one before every second is skipped.
        name: the thread's name.
    """

    def __init__(self, pipeline: Pipeline | Callable[[], Pipeline], clock: Clock, *, max_lag_frames: int = 2,
                 name: str = "byogg-perception") -> None:
        self._factory = None if isinstance(pipeline, Pipeline) else pipeline
        self.pipeline: Pipeline | None = pipeline if isinstance(pipeline, Pipeline) else None
        self.failed: BaseException | None = None  # the pipeline could not be built
        self.clock = clock
        self.max_lag_frames = int(max_lag_frames)
        self._skipped_last = False
        self._jobs: queue.Queue[Any] = queue.Queue()
        self._results: deque[JobResult] = deque()
        self._lock = threading.Lock()
        self._idle = threading.Condition(self._lock)
        self._generation = 0
        self._queued = 0  # jobs submitted and not finished (or dropped)
        self._started_s: float | None = None  # when the running job started (None: none runs)
        self._current: Job | None = None  # the running job
        self._abandoned = False
        self._thread = threading.Thread(target=self._run, name=name, daemon=True)
        self._thread.start()

    # -- the loop's side -------------------------------------------------------------------------
    @property
    def generation(self) -> int:
        return self._generation

    def submit(self, kind: str, frame: RgbFrame) -> Job:
        """Queue a ``"reference"`` or ``"step"`` job for ``frame`` (in the current generation)."""
        if kind not in ("reference", "step"):
            raise ValueError(f"job kind: expected 'reference' or 'step', got {kind!r}")
        with self._lock:
            job = Job(kind, frame, self._generation)
            self._queued += 1
        self._jobs.put(job)
        return job

    def poll(self) -> list[JobResult]:
        """The results finished since the last call, in job order (stale generations left out)."""
        with self._lock:
            out = [r for r in self._results if r.job.generation == self._generation]
            self._results.clear()
        return out

    def cancel(self) -> None:
        """Drop the queued jobs; the results of every job submitted so far become stale."""
        with self._lock:
            self._generation += 1
            self._results.clear()
        stop = False
        while True:
            try:
                item = self._jobs.get_nowait()
            except queue.Empty:
                break
            if item is _STOP:
                stop = True
                continue
            with self._lock:
                self._queued -= 1
                self._idle.notify_all()
        if stop:  # a stop asked before stays asked
            self._jobs.put(_STOP)

    @property
    def pending(self) -> int:
        """Jobs submitted and not yet finished (the running one included)."""
        with self._lock:
            return self._queued

    @property
    def current(self) -> Job | None:
        """The running job (None when none runs)."""
        return self._current

    def busy_s(self, now_s: float) -> float:
        """How long the running job has run at ``now_s`` (0 when none runs)."""
        started = self._started_s
        return 0.0 if started is None else max(0.0, now_s - started)

    def wait_result(self, timeout_s: float) -> bool:
        """Wait (real time) until a result of the current generation is ready; False on the time-out."""
        if timeout_s <= 0:
            return bool(self._results)
        with self._idle:
            return self._idle.wait_for(lambda: any(r.job.generation == self._generation for r in self._results),
                                       timeout=timeout_s)

    def wait_idle(self, timeout_s: float) -> bool:
        """Wait (real time) until every submitted job has finished; False on the time-out (tests settle with it)."""
        with self._idle:
            return self._idle.wait_for(lambda: self._queued == 0, timeout=timeout_s)

    def stop(self, timeout_s: float = 1.0) -> bool:
        """Drop the queued jobs and end the thread after its running job; True when it ended within ``timeout_s``."""
        self.cancel()
        self._jobs.put(_STOP)
        self._thread.join(timeout_s)
        return not self._thread.is_alive()

    def abandon(self) -> None:
        """Give the worker up (its job overran): drop its jobs, ignore whatever it still returns, let its thread
        end by itself when the job ever does (a daemon thread does not keep the process alive)."""
        self._abandoned = True
        self.cancel()
        self._jobs.put(_STOP)

    @property
    def alive(self) -> bool:
        return self._thread.is_alive()

    # -- the worker's thread ---------------------------------------------------------------------
    def _run(self) -> None:
        if self._factory is not None:
            try:
                self.pipeline = self._factory()
            except Exception as exc:  # the loop reports it (the safe state) and ends the session
                self.failed = exc
                logger.error("perception worker: the pipeline could not be built: %s", exc)
                self.cancel()
                return
        while True:
            job = self._jobs.get()
            if job is _STOP:
                return
            if job.generation != self._generation:  # cancelled while queued
                self._done(None)
                continue
            if job.kind == "step" and not self._skipped_last and self._jobs.qsize() > self.max_lag_frames:
                self._skipped_last = True  # behind: this frame is left out (every second one while behind)
                t = float(self.clock())
                self._done(JobResult(job, None, None, t, t, skipped=True))
                continue
            self._skipped_last = False
            self._current = job
            self._started_s = t0 = float(self.clock())
            value, error = None, None
            try:
                value = self._do(job)
            except Exception as exc:  # handed to the loop, which decides (the safe state)
                error = exc
            self._started_s, self._current = None, None
            result = JobResult(job, value, error, t0, float(self.clock()))
            if self._abandoned:
                logger.warning("perception worker: an abandoned %s job ended after all", job.kind)
            self._done(result)

    def _done(self, result: JobResult | None) -> None:
        with self._lock:
            if result is not None and result.job.generation == self._generation and not self._abandoned:
                self._results.append(result)
            self._queued = max(0, self._queued - 1)
            self._idle.notify_all()

    def _do(self, job: Job) -> Any:
        assert self.pipeline is not None
        if job.kind == "reference":
            self.pipeline.reset()
            return self.pipeline.on_trigger(job.frame)
        return approach_step(self.pipeline, job.frame)
