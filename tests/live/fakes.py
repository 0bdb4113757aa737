"""Fakes for the live loop's tests: a test clock, a camera and an EMG source on it, and pipeline stages that
approach one known grasp (with faults to inject: raise, hang, lose tracking).

Time is virtual: :class:`TestClock` moves only when the camera waits for its next frame (``read``) or a test
moves it, so a test's event times are exact and a test takes milliseconds. The perception worker still runs
on its own thread: :func:`drive` lets each tick's jobs finish (``wait_idle``) before the next tick, so the
results reach the loop in the tick after their frames, every run the same.
"""

from __future__ import annotations

import threading
from collections.abc import Callable

import numpy as np

from byogg.control import CoContractionDetector, ControllerConfig
from byogg.errors import DeviceNotConnectedError, InputError
from byogg.geometry.camera import Intrinsics
from byogg.hand.hannes import HannesHand
from byogg.hw.simulated import SimulatedProsthesis
from byogg.hw.sources import EmgSample
from byogg.live.config import LiveSettings
from byogg.live.loop import LiveLoop
from byogg.pipeline import Pipeline
from byogg.pointcloud import CloudConfig
from byogg.types import DepthMap, GraspSet, OdometryResult, RgbFrame

K_SMALL = Intrinsics(fx=30.0, fy=30.0, cx=15.5, cy=11.5, width_px=32, height_px=24)

# one grasp straight ahead: contact 0.40 m along the optical axis, approach +z, baseline +x, 4 cm wide;
# its centre (origin + 0.0584 a) is at (0.02, 0, 0.355)
GRASP_CONTACT_M = (0.0, 0.0, 0.40)


class TestClock:
    """A settable session clock (seconds); thread-safe reads."""

    __test__ = False

    def __init__(self, t0_s: float = 100.0) -> None:
        self._t = float(t0_s)
        self._lock = threading.Lock()

    def __call__(self) -> float:
        with self._lock:
            return self._t

    def set(self, t_s: float) -> None:
        with self._lock:
            self._t = max(self._t, float(t_s))

    def advance(self, dt_s: float) -> None:
        with self._lock:
            self._t += float(dt_s)


def make_frame(i: int, t_s: float) -> RgbFrame:
    img = np.full((K_SMALL.height_px, K_SMALL.width_px, 3), (i * 7) % 256, np.uint8)
    return RgbFrame(image_rgb_u8=img, intrinsics=K_SMALL, timestamp_s=t_s, index=i)


class FakeCamera:
    """Frame ``i`` is captured at ``origin + i / fps``; none in the ``stalls`` windows ``(from_s, to_s)``
    (session times); ``read`` raises ``error`` once the clock reaches ``raise_at_s``; after ``n_frames`` it is
    exhausted when ``ends`` (else it stalls). ``intrinsics`` are the frames' (``frame_fn``'s)."""

    def __init__(self, clock: TestClock, *, fps: float = 30.0, n_frames: int = 10_000,
                 stalls: tuple[tuple[float, float], ...] = (), raise_at_s: float | None = None,
                 error: Exception | None = None, ends: bool = False,
                 frame_fn: Callable[[int, float], RgbFrame] = make_frame, intrinsics: Intrinsics = K_SMALL) -> None:
        self.clock, self._fps, self.n_frames = clock, float(fps), n_frames
        self._intrinsics = intrinsics  # the frames' (frame_fn's): the loop leaves out a frame of another size
        self.stalls, self.raise_at_s, self.ends, self.frame_fn = stalls, raise_at_s, ends, frame_fn
        self.error = error or DeviceNotConnectedError("camera: the device was unplugged")
        self.origin = 0.0
        self.next_i = 0
        self._dropped = 0
        self.opened = self.closed = False
        self.reads: list[float] = []

    @property
    def intrinsics(self) -> Intrinsics:
        return self._intrinsics

    @property
    def fps(self) -> float:
        return self._fps

    @property
    def dropped(self) -> int:
        return self._dropped

    @property
    def exhausted(self) -> bool:
        return self.ends and self.next_i >= self.n_frames

    def open(self, clock) -> None:  # noqa: ANN001
        self.opened = True
        self.origin = clock()

    def _t(self, i: int) -> float:
        return self.origin + i / self._fps

    def _skip_stalled(self) -> None:
        while self.next_i < self.n_frames and any(a <= self._t(self.next_i) < b for a, b in self.stalls):
            self.next_i += 1

    def read(self, timeout_s: float) -> RgbFrame | None:
        now = self.clock()
        self.reads.append(now)
        if self.raise_at_s is not None and now >= self.raise_at_s:
            raise self.error
        self._skip_stalled()
        if self.next_i >= self.n_frames:
            if not self.ends:
                self.clock.advance(timeout_s)
            return None
        due = self.next_i
        while due + 1 < self.n_frames and self._t(due + 1) <= now:  # frames captured meanwhile: the newest
            due += 1
        if self._t(due) > now + timeout_s:
            self.clock.advance(timeout_s)
            return None
        self._dropped += due - self.next_i
        self.next_i = due + 1
        self.clock.set(self._t(due))
        return self.frame_fn(due, self._t(due))

    def close(self) -> None:
        self.closed = True

    def __enter__(self) -> FakeCamera:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def cocontraction_at(*t_s: float, width_s: float = 0.2) -> Callable[[float], tuple[float, float]]:
    """EMG envelopes at rest (0.2) with a co-contraction (both 3.0) from each ``t_s`` (session time)."""

    def env(t: float) -> tuple[float, float]:
        on = any(a <= t < a + width_s for a in t_s)
        return (3.0, 3.0) if on else (0.2, 0.2)

    return env


class FakeEmg:
    """Samples every ``1 / rate_hz`` s of session time from ``envelope(t)``, each delivered ``lag_s`` after its
    time; none in the ``silences`` windows; ``read`` raises ``error`` from ``raise_at_s``."""

    def __init__(self, clock: TestClock, envelope: Callable[[float], tuple[float, float]] | None = None, *,
                 rate_hz: float = 100.0, silences: tuple[tuple[float, float], ...] = (),
                 raise_at_s: float | None = None, error: Exception | None = None, lag_s: float = 0.0) -> None:
        self.clock, self.rate_hz, self.silences, self.raise_at_s = clock, rate_hz, silences, raise_at_s
        self.lag_s = lag_s
        self.envelope = envelope or cocontraction_at()
        self.error = error or InputError("emg: the stream closed")
        self.k = 0
        self.t0 = 0.0
        self.opened = self.closed = False

    def open(self, clock) -> None:  # noqa: ANN001
        self.opened = True
        self.t0 = clock()
        self.k = 1

    def read(self) -> list[EmgSample]:
        now = self.clock()
        if self.raise_at_s is not None and now >= self.raise_at_s:
            raise self.error
        out = []
        while self.t0 + self.k / self.rate_hz <= now - self.lag_s:
            t = self.t0 + self.k / self.rate_hz
            self.k += 1
            if any(a <= t < b for a, b in self.silences):
                continue
            o, c = self.envelope(t)
            out.append(EmgSample(t, o, c))
        return out

    def close(self) -> None:
        self.closed = True

    def __enter__(self) -> FakeEmg:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


class FakeDepth:
    """A constant 0.5 m depth; ``fail_with`` raises it, ``hang`` blocks until the event is set."""

    def __init__(self) -> None:
        self.fail_with: Exception | None = None
        self.hang: threading.Event | None = None
        self.calls = 0

    def predict(self, frame: RgbFrame) -> DepthMap:
        self.calls += 1
        if self.hang is not None:
            self.hang.wait(10.0)
        if self.fail_with is not None:
            raise self.fail_with
        return DepthMap.from_raw(np.full((frame.intrinsics.height_px, frame.intrinsics.width_px), 0.5), frame.intrinsics)


class FakeGrasps:
    """One grasp ahead of F0 (``GRASP_CONTACT_M``), or none with ``empty``."""

    def __init__(self) -> None:
        self.empty = False

    def generate(self, cloud, *, rng) -> GraspSet:  # noqa: ANN001
        if self.empty:
            return GraspSet.empty()
        return GraspSet(contacts_m=np.array([GRASP_CONTACT_M]), approaches=np.array([[0.0, 0.0, 1.0]]),
                        baselines=np.array([[1.0, 0.0, 0.0]]), widths_m=np.array([0.04]), scores=np.array([0.9]))


class FakeOdometry:
    """The camera moves ``step_m`` along +z per frame since F0 (by frame index); ``lost`` frames are not
    tracked; ``fail_at`` (a frame index) raises ``fail_with``; ``hang_at`` blocks until ``hang`` is set."""

    def __init__(self, step_m: float = 0.02) -> None:
        self.step_m = step_m
        self.index0 = 0
        self.lost: set[int] = set()
        self.fail_at: int | None = None
        self.fail_with: Exception = InputError("odometry: no features")
        self.hang_at: int | None = None
        self.hang = threading.Event()
        self.updates: list[int] = []

    def _pose(self, frame: RgbFrame, ok: bool) -> OdometryResult:
        T = np.eye(4)
        T[2, 3] = self.step_m * (frame.index - self.index0)
        return OdometryResult(T_world_cam=T, tracking_ok=ok, timestamp_s=frame.timestamp_s, index=frame.index)

    def start(self, frame0: RgbFrame, depth0: DepthMap) -> OdometryResult:
        self.index0 = frame0.index
        return self._pose(frame0, True)

    def update(self, frame: RgbFrame) -> OdometryResult:
        self.updates.append(frame.index)
        if self.hang_at is not None and frame.index >= self.hang_at:
            self.hang.wait(10.0)
        if self.fail_at is not None and frame.index >= self.fail_at:
            raise self.fail_with
        return self._pose(frame, frame.index not in self.lost)

    def reset(self) -> None:
        self.updates.clear()


def fake_pipeline(*, step_m: float = 0.02) -> Pipeline:
    """A real :class:`Pipeline` on the fake stages (the real Hannes hand model and its limits)."""
    return Pipeline(depth=FakeDepth(), grasps=FakeGrasps(), odometry=FakeOdometry(step_m), hand=HannesHand(),
                    cloud=CloudConfig(n_points=200), names={"depth": "fake", "grasps": "fake",
                                                           "odometry": "fake", "hand": "hannes"})


class Recorder:
    """An observer keeping every event."""

    def __init__(self) -> None:
        self.events: list = []
        self.closed = False

    def handle(self, event) -> None:  # noqa: ANN001
        self.events.append(event)

    def close(self) -> None:
        self.closed = True

    def of(self, cls: type) -> list:
        return [e for e in self.events if isinstance(e, cls)]


FAST_CONTROLLER = ControllerConfig(t_grasp_s=0.3, hold_s=0.3, release_s=0.2)


def make_loop(clock: TestClock, *, camera: FakeCamera | None = None, emg: FakeEmg | None = None, hand=None,  # noqa: ANN001
              pipeline: Pipeline | None = None, settings: LiveSettings | None = None,
              controller: ControllerConfig = FAST_CONTROLLER, observers=(), critical=(),  # noqa: ANN001
              pipeline_factory=None) -> tuple[LiveLoop, Recorder]:  # noqa: ANN001
    """A loop on fakes, opened and started (the hand connected and home), with a recording observer."""
    camera = camera or FakeCamera(clock)
    emg = emg or FakeEmg(clock, cocontraction_at(clock() + 0.5))
    hand = hand or SimulatedProsthesis(clock=clock)
    camera.open(clock)
    emg.open(clock)
    hand.connect()
    hand.go_home()
    rec = Recorder()
    loop = LiveLoop(camera=camera, emg=emg, hand=hand, pipeline=pipeline or fake_pipeline(),
                    controller=controller, trigger=CoContractionDetector(), settings=settings or LiveSettings(),
                    observers=[rec, *observers], critical=critical, clock=clock,
                    pipeline_factory=pipeline_factory or fake_pipeline, components={"camera": "fake"},
                    sleep=clock.advance)
    loop.start()
    return loop, rec


def drive(loop: LiveLoop, until_s: float, *, settle_s: float = 2.0, max_ticks: int = 100_000) -> bool:
    """Tick until the clock reaches ``until_s`` or the loop ends (False then); each tick's worker jobs finish
    before the next tick (up to ``settle_s`` of real time: a hung job is left hanging)."""
    for _ in range(max_ticks):
        if loop.clock() >= until_s:
            return True
        going = loop.tick()
        if loop.worker is not None:
            loop.worker.wait_idle(settle_s)
        if not going:
            return False
    raise AssertionError("drive: too many ticks")
