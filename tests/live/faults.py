"""Fault injection for the live loop's tests: wrappers around the camera, EMG, depth, odometry, grasp generator
and hand that raise, hang or return bad data once a :class:`Cue` is armed, a recorder whose writes fail with
ENOSPC, a clock that runs in real time for the cells that use a real zenoh link, and a loopback TCP relay whose
link can be cut (the connection stays open and goes silent, as a pulled cable or a dead Wi-Fi).

Every wrapper delegates to the fake it wraps (:mod:`fakes`) until the cue is armed; the first faulty call's time
(the session clock) is the fault's time :attr:`Cue.fault_s`.
"""

from __future__ import annotations

import errno
import socket
import threading
import time

import numpy as np
from fakes import FakeCamera, FakeEmg, FakeGrasps, FakeOdometry

import byogg.live.recorder as recorder_module
from byogg.errors import InputError
from byogg.geometry.camera import Intrinsics
from byogg.hw.simulated import SimulatedProsthesis
from byogg.hw.sources import EmgSample
from byogg.types import DepthMap, GraspSet, RgbFrame

HANG_S = 30.0  # a hang lasts this long (real time) unless released


class Cue:
    """When the fault starts: :meth:`arm` (from an observer, at a state's entry); ``fault_s`` is the first faulty
    call's session time (or the arming time for faults that are not calls)."""

    def __init__(self, clock) -> None:  # noqa: ANN001
        self.clock = clock
        self.armed = False
        self.armed_s: float | None = None
        self.fault_s: float | None = None
        self.mark: int | None = None  # the hand's record count when the fault came (commands after it follow)
        self.release = threading.Event()  # ends every hang

    def arm(self) -> None:
        if not self.armed:
            self.armed, self.armed_s = True, float(self.clock())

    def hit(self) -> bool:
        """True once armed; the first call records the fault's time."""
        if self.armed and self.fault_s is None:
            self.fault_s = float(self.clock())
        return self.armed

    def hang(self) -> None:
        self.release.wait(HANG_S)


# -- sources -----------------------------------------------------------------------------------------------
K_WRONG = Intrinsics(fx=20.0, fy=20.0, cx=7.5, cy=5.5, width_px=16, height_px=12)


class FaultyCamera(FakeCamera):
    """``stall``: no frame once armed (they are captured and lost); ``wrong_size``: every frame once armed is
    16x12 (with matching intrinsics) where the camera reports 32x24."""

    def __init__(self, clock, cue: Cue, mode: str, **kw) -> None:  # noqa: ANN001
        super().__init__(clock, **kw)
        self.cue, self.mode = cue, mode

    def read(self, timeout_s: float) -> RgbFrame | None:
        frame = super().read(timeout_s)
        if frame is None or not self.cue.hit():
            return frame
        if self.mode == "stall":
            return None
        img = np.full((K_WRONG.height_px, K_WRONG.width_px, 3), 90, np.uint8)
        return RgbFrame(image_rgb_u8=img, intrinsics=K_WRONG, timestamp_s=frame.timestamp_s, index=frame.index)


class FaultyEmg(FakeEmg):
    """``lost``: no sample once armed; ``garbage``: once armed, each read also carries a sample stamped in the
    future (+1000 s), one from the past, a duplicate and negative and huge envelopes on one channel."""

    def __init__(self, clock, cue: Cue, mode: str, *args, **kw) -> None:  # noqa: ANN001
        super().__init__(clock, *args, **kw)
        self.cue, self.mode = cue, mode

    def read(self) -> list[EmgSample]:
        out = super().read()
        if not self.cue.hit():
            return out
        if self.mode == "lost":
            return []
        now = float(self.clock())
        junk = [EmgSample(now + 1000.0, 0.2, 0.2), EmgSample(now - 5.0, 3.0, 3.0), EmgSample(now, -7.0, 0.2),
                EmgSample(now, 1e9, 0.2)]
        return [*out, *junk, *out[-1:]]


# -- pipeline stages ---------------------------------------------------------------------------------------
class FaultyDepth:
    """A constant 0.5 m depth; once armed ``nan`` (every pixel NaN), ``empty`` (no valid pixel)."""

    def __init__(self, cue: Cue, mode: str) -> None:
        self.cue, self.mode = cue, mode

    def predict(self, frame: RgbFrame) -> DepthMap:
        h, w = frame.intrinsics.height_px, frame.intrinsics.width_px
        if not self.cue.hit():
            return DepthMap.from_raw(np.full((h, w), 0.5), frame.intrinsics)
        if self.mode == "nan":
            return DepthMap.from_raw(np.full((h, w), np.nan), frame.intrinsics)
        return DepthMap.from_raw(np.zeros((h, w)), frame.intrinsics)


class CloudGrasps(FakeGrasps):
    """The fakes' grasp ahead, but none from a cloud without points (as any real generator)."""

    def generate(self, cloud, *, rng):  # noqa: ANN001
        if len(cloud.points_cam_m) == 0:
            return GraspSet.empty()
        return super().generate(cloud, rng=rng)


class FaultyGrasps(CloudGrasps):
    """Once armed: ``raise`` (an InputError, the component's own), ``hang`` (until the cue's release)."""

    def __init__(self, cue: Cue, mode: str) -> None:
        super().__init__()
        self.cue, self.mode = cue, mode

    def generate(self, cloud, *, rng):  # noqa: ANN001
        if self.cue.hit():
            if self.mode == "hang":
                self.cue.hang()
            raise InputError("grasps: the generator failed (injected)")
        return super().generate(cloud, rng=rng)


class FaultyOdometry(FakeOdometry):
    """Once armed, ``start`` (the reference) and ``update`` (the approach) raise an InputError."""

    def __init__(self, cue: Cue, step_m: float = 0.02) -> None:
        super().__init__(step_m)
        self.cue = cue

    def start(self, frame0, depth0):  # noqa: ANN001
        if self.cue.hit():
            raise InputError("odometry: no features (injected)")
        return super().start(frame0, depth0)

    def update(self, frame):  # noqa: ANN001
        if self.cue.hit():
            raise InputError("odometry: no features (injected)")
        return super().update(frame)


# -- the hand ----------------------------------------------------------------------------------------------
class FaultyHand(SimulatedProsthesis):
    """A simulated hand whose ``op`` (``send``, ``close_fingers`` or ``go_home``) raises an OSError (``raise``) or
    blocks (``hang``, until the cue's release) once armed."""

    def __init__(self, clock, cue: Cue, mode: str, op: str) -> None:  # noqa: ANN001
        super().__init__(clock=clock)
        self.cue, self.mode, self.op = cue, mode, op
        self.failed = False

    def _maybe_fail(self, op: str) -> None:
        if op == self.op and self.cue.hit():
            if not self.failed:  # the commands after the fault are those after this call
                self.failed, self.cue.mark = True, len(self.records)
            if self.mode == "hang":
                self.cue.hang()
            raise OSError(errno.EIO, "Input/output error (injected)")

    def send(self, cmd, *, fingers=False):  # noqa: ANN001
        self._maybe_fail("send")
        super().send(cmd, fingers=fingers)

    def close_fingers(self, fingers_cmd, *, thumb=None):  # noqa: ANN001
        self._maybe_fail("close_fingers")
        super().close_fingers(fingers_cmd, thumb=thumb)

    def go_home(self):
        self._maybe_fail("go_home")
        super().go_home()


def disk_full(monkeypatch, cue: Cue) -> None:  # noqa: ANN001
    """The recorder's writes fail with ENOSPC once ``cue`` is armed (the OS error a full disk gives)."""
    real = recorder_module._write_some

    def write_some(f, data):  # noqa: ANN001
        if cue.hit():
            raise OSError(errno.ENOSPC, "No space left on device")
        return real(f, data)

    monkeypatch.setattr(recorder_module, "_write_some", write_some)


# -- real time, a cuttable link ----------------------------------------------------------------------------
class RealClock:
    """The fakes' clock in real time (``time.monotonic``): ``set`` and ``advance`` sleep instead of moving it."""

    __test__ = False

    def __call__(self) -> float:
        return time.monotonic()

    def set(self, t_s: float) -> None:
        dt = float(t_s) - time.monotonic()
        if dt > 0:
            time.sleep(dt)

    def advance(self, dt_s: float) -> None:
        if dt_s > 0:
            time.sleep(float(dt_s))


class Relay:
    """A loopback TCP relay from ``127.0.0.1:<port>`` to ``target_port``: :meth:`cut` stops relaying in both
    directions, the connections staying open (the peer goes silent, no connection closes: a dropped link)."""

    def __init__(self, target_port: int) -> None:
        self.target_port = target_port
        self.cut_event = threading.Event()
        self._srv = socket.socket()
        self._srv.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        self._srv.bind(("127.0.0.1", 0))
        self._srv.listen(8)
        self.port = self._srv.getsockname()[1]
        self._socks: list[socket.socket] = [self._srv]
        self._closed = False
        threading.Thread(target=self._accept, daemon=True, name="relay-accept").start()

    @property
    def endpoint(self) -> str:
        return f"tcp/127.0.0.1:{self.port}"

    def _accept(self) -> None:
        while not self._closed:
            try:
                a, _ = self._srv.accept()
            except OSError:
                return
            try:
                b = socket.create_connection(("127.0.0.1", self.target_port))
            except OSError:  # the node is gone: so is this connection
                a.close()
                continue
            self._socks += [a, b]
            for src, dst in ((a, b), (b, a)):
                threading.Thread(target=self._pump, args=(src, dst), daemon=True, name="relay-pump").start()

    def _pump(self, src: socket.socket, dst: socket.socket) -> None:
        while True:
            try:
                data = src.recv(65536)
            except OSError:
                return
            if not data:
                return
            if self.cut_event.is_set():
                continue  # swallowed: the link is down, nobody is told
            try:
                dst.sendall(data)
            except OSError:
                return

    def cut(self) -> None:
        self.cut_event.set()

    def close(self) -> None:
        self._closed = True
        for s in self._socks:
            try:
                s.close()
            except OSError:
                pass


