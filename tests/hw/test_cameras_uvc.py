"""The ``uvc`` camera against a fake that follows OpenCV's documented ``cv2.VideoCapture`` API.

The fake (``VideoCapture(index_or_path, apiPreference)``, ``isOpened``, ``set``/``get`` of
``CAP_PROP_FRAME_WIDTH/HEIGHT/FPS/FOURCC``, ``grab``, ``retrieve``, ``read`` -> ``(ok, BGR frame)``,
``release``) replaces ``cv2.VideoCapture``. It either runs freely at its frame rate or is *gated*:
``grab`` blocks until the test lets a frame out, which makes the newest-frame and drop counts exact.
"""

from __future__ import annotations

import threading
import time

import cv2
import numpy as np
import pytest

from byogg.errors import CalibrationError, ConfigError, DeviceNotConnectedError
from byogg.hw.cameras.uvc import UvcCamera, UvcConfig
from byogg.hw.sources import CAMERA, CameraSource

MJPG = cv2.VideoWriter_fourcc(*"MJPG")
YUYV = cv2.VideoWriter_fourcc(*"YUYV")


class FakeCapture:
    """A UVC device behind the ``cv2.VideoCapture`` API (the methods and properties the docs give).

    Args:
        sizes: the frame sizes (w, h) the device offers; the first is its default.
        fps: the rate it runs at when free-running (it reports it through ``CAP_PROP_FPS``).
        gated: ``grab`` waits for :meth:`let_out` instead of the frame period.
        present: False = nothing at that index/path (``isOpened()`` is False).
        select_timeout_s: how long a gated ``grab`` blocks before it fails (V4L2's select timeout).
    """

    def __init__(self, device, api=cv2.CAP_ANY, *, sizes=((64, 48),), fps=200.0, gated=False, present=True,
                 select_timeout_s=0.5):
        self.device, self.api = device, api
        self.sizes, self.fps, self.gated = list(sizes), float(fps), gated
        self.size = self.sizes[0]
        self.fourcc = YUYV
        self.opened = present
        self.select_timeout_s = select_timeout_s
        self.set_calls: list[tuple[int, float]] = []
        self.frames_out = 0
        self.grabs = 0  # grab() calls started
        self.fail_next = 0  # grabs that fail (a transient glitch); -1 = all from now on
        self.released = False
        self.release_thread: str | None = None
        self._gate = threading.Semaphore(0)
        self._grabbed = False
        self._lock = threading.Lock()

    # -- the cv2.VideoCapture API ----------------------------------------------------------------------
    def isOpened(self):  # noqa: N802 - OpenCV's name
        return self.opened

    def set(self, prop, value):
        self.set_calls.append((prop, value))
        if prop == cv2.CAP_PROP_FOURCC:
            if int(value) in (MJPG, YUYV):
                self.fourcc = int(value)
                return True
            return False
        if prop == cv2.CAP_PROP_FRAME_WIDTH:
            match = [s for s in self.sizes if s[0] == int(value)]
            if match:
                self.size = match[0]
            return bool(match)
        if prop == cv2.CAP_PROP_FRAME_HEIGHT:
            match = [s for s in self.sizes if s == (self.size[0], int(value))]
            if match:
                self.size = match[0]
            return bool(match)
        if prop == cv2.CAP_PROP_FPS:
            return True  # accepted, but the device keeps its own rate (as many do)
        return False

    def get(self, prop):
        return {
            cv2.CAP_PROP_FRAME_WIDTH: float(self.size[0]),
            cv2.CAP_PROP_FRAME_HEIGHT: float(self.size[1]),
            cv2.CAP_PROP_FPS: self.fps,
            cv2.CAP_PROP_FOURCC: float(self.fourcc),
        }.get(prop, 0.0)

    def grab(self):
        with self._lock:
            self.grabs += 1
        if not self.opened:
            return False
        if self.gated:
            if not self._gate.acquire(timeout=self.select_timeout_s):
                return False
        else:
            time.sleep(1.0 / self.fps)
        if self.fail_next:
            self.fail_next -= 1 if self.fail_next > 0 else 0
            return False
        self._grabbed = True
        return self.opened

    def retrieve(self):
        if not self._grabbed:
            return False, None
        self._grabbed = False
        w, h = self.size
        bgr = np.empty((h, w, 3), np.uint8)
        bgr[...] = (10, 20, 30)  # B, G, R
        bgr[0, 0] = (self.frames_out % 256, 0, 0)  # the frame counter, in blue
        self.frames_out += 1
        return True, bgr

    def read(self):
        return self.retrieve() if self.grab() else (False, None)

    def release(self):
        self.released = True
        self.opened = False
        self.release_thread = threading.current_thread().name

    # -- test controls ---------------------------------------------------------------------------------
    def let_out(self, n=1):
        for _ in range(n):
            self._gate.release()

    def unplug(self):
        self.opened = False
        self.let_out(1)


@pytest.fixture
def fake(monkeypatch):
    """Patch ``cv2.VideoCapture``; ``fake.kw`` holds the next device's settings, ``fake.made`` the devices."""

    class Factory:
        kw: dict = {}
        made: list[FakeCapture] = []

        def __call__(self, device, api=cv2.CAP_ANY):
            cap = FakeCapture(device, api, **self.kw)
            self.made.append(cap)
            return cap

    factory = Factory()
    factory.kw, factory.made = {}, []
    monkeypatch.setattr(cv2, "VideoCapture", factory)
    return factory


@pytest.fixture
def calib(tmp_path):
    def write(text="50 52 31.5 23.5\n64 48\n"):
        p = tmp_path / "intrinsics.txt"
        p.write_text(text)
        return str(p)

    return write


def _clock():
    t0 = time.monotonic()
    return lambda: 100.0 + (time.monotonic() - t0)  # a session clock that is not time.monotonic


def _wait(cond, timeout_s=2.0):
    t_end = time.monotonic() + timeout_s
    while not cond():
        assert time.monotonic() < t_end, "timed out waiting"
        time.sleep(0.002)


def test_smoke_frames_are_rgb_on_the_session_clock(fake, calib):
    cam = CAMERA.create("uvc", device="/dev/video7", intrinsics_path=calib(), width_px=64, height_px=48, fps=200.0)
    assert isinstance(cam, CameraSource) and not cam.is_open and cam.intrinsics is None
    clock = _clock()
    cam.open(clock)
    try:
        dev = fake.made[0]
        assert dev.device == "/dev/video7" and dev.api == cv2.CAP_ANY
        # FOURCC first, then the size, then the rate
        assert [p for p, _ in dev.set_calls] == [cv2.CAP_PROP_FOURCC, cv2.CAP_PROP_FRAME_WIDTH,
                                                 cv2.CAP_PROP_FRAME_HEIGHT, cv2.CAP_PROP_FPS]
        assert dev.set_calls[0][1] == MJPG and dev.set_calls[1][1] == 64 and dev.set_calls[2][1] == 48
        assert cam.fps == 200.0
        K = cam.intrinsics
        assert (K.fx, K.fy, K.cx, K.cy, K.width_px, K.height_px) == (50.0, 52.0, 31.5, 23.5, 64, 48)
        frames = []
        while len(frames) < 5:
            t_before = clock()
            f = cam.read(1.0)
            assert f is not None
            assert f.timestamp_s <= clock() and f.timestamp_s >= 100.0
            assert f.timestamp_s >= t_before - 0.5  # the newest frame, not an old one
            frames.append(f)
        for f in frames:
            assert f.image_rgb_u8.shape == (48, 64, 3) and f.image_rgb_u8.dtype == np.uint8
            assert tuple(f.image_rgb_u8[10, 10]) == (30, 20, 10)  # BGR (10, 20, 30) -> RGB
            assert f.image_rgb_u8[0, 0, 2] == f.index % 256  # blue channel holds the device's counter
            assert f.depth_sensor_m is None and f.intrinsics == K
        idx = [f.index for f in frames]
        ts = [f.timestamp_s for f in frames]
        assert idx == sorted(set(idx)) and ts == sorted(ts)
    finally:
        cam.close()
    assert dev.released and dev.release_thread != threading.current_thread().name  # released by the capture thread


def test_smoke_index_device_and_backend(fake, calib):
    with UvcCamera(UvcConfig(device="2", api="v4l2", intrinsics_path=calib(), mjpg=False)) as cam:
        assert cam.read(1.0) is not None
    dev = fake.made[0]
    assert dev.device == 2 and dev.api == cv2.CAP_V4L2
    assert cv2.CAP_PROP_FOURCC not in [p for p, _ in dev.set_calls]
    assert dev.released


def test_feature_intrinsics_without_a_size_take_the_frame_size(fake, calib):
    fake.kw = {"sizes": ((64, 48), (32, 24))}
    with UvcCamera(UvcConfig(intrinsics_path=calib("40 40 16 12\n"), width_px=32, height_px=24)) as cam:
        assert cam.intrinsics.size_wh == (32, 24)
        assert cam.read(1.0).image_rgb_u8.shape == (24, 32, 3)


def test_exception_intrinsics_for_another_size(fake, calib):
    fake.kw = {"sizes": ((64, 48), (32, 24))}
    cam = UvcCamera(UvcConfig(intrinsics_path=calib("500 500 320 240\n640 480\n"), width_px=640, height_px=480))
    with pytest.raises(CalibrationError, match=r"for 640x480 images but uvc camera 0 delivers 64x48 frames"):
        cam.open(_clock())
    assert not cam.is_open and fake.made[0].released


def test_exception_intrinsics_file_missing_fails_before_the_device(fake, tmp_path):
    cam = UvcCamera(UvcConfig(intrinsics_path=str(tmp_path / "nope.txt")))
    with pytest.raises(CalibrationError, match="intrinsics file not found"):
        cam.open(_clock())
    assert fake.made == []  # the device was never touched


@pytest.mark.parametrize("text, match", [("1 2 3\n", "four numbers"), ("a b c d\n", "four numbers"),
                                         ("1 2 3 4\n64\n", "width height"), ("0 2 3 4\n64 48\n", "fx > 0")])
def test_exception_malformed_intrinsics(fake, calib, text, match):
    with pytest.raises(CalibrationError, match=match):
        UvcCamera(UvcConfig(intrinsics_path=calib(text))).open(_clock())


def test_feature_newest_frame_and_drop_count(fake, calib):
    fake.kw = {"gated": True}
    cam = UvcCamera(UvcConfig(intrinsics_path=calib()))
    fake_dev = []
    try:
        # open waits for the first frame: let it out from another thread once the device exists
        def first():
            _wait(lambda: fake.made)
            fake_dev.append(fake.made[0])
            fake.made[0].let_out(1)

        t = threading.Thread(target=first)
        t.start()
        cam.open(_clock())
        t.join()
        dev = fake_dev[0]
        f0 = cam.read(1.0)
        assert f0.index == 0 and cam.dropped == 0
        dev.let_out(5)
        _wait(lambda: dev.grabs == 7)  # frames 1..5 are in; the thread waits in the 7th grab
        f5 = cam.read(1.0)
        assert f5.index == 5 and cam.dropped == 4  # frames 1..4 replaced by newer ones
        assert f5.timestamp_s > f0.timestamp_s
        t_asked = time.monotonic()
        assert cam.read(0.1) is None  # a device that stops delivering: nothing, no error
        assert time.monotonic() - t_asked >= 0.09
        dev.let_out(1)
        f6 = cam.read(1.0)
        assert f6.index == 6 and cam.dropped == 4
    finally:
        cam.close()
    assert cam.dropped == 4  # still reported after close


def _open_gated(fake, cam, n_first=1):
    def first():
        _wait(lambda: fake.made)
        fake.made[-1].let_out(n_first)

    t = threading.Thread(target=first)
    t.start()
    cam.open(_clock())
    t.join()
    return fake.made[-1]


def test_exception_device_unplugged_raises_on_the_next_read(fake, calib):
    fake.kw = {"gated": True}
    cam = UvcCamera(UvcConfig(intrinsics_path=calib()))
    dev = _open_gated(fake, cam)
    try:
        assert cam.read(1.0).index == 0
        dev.unplug()
        with pytest.raises(DeviceNotConnectedError, match=r"isOpened\(\) is False"):
            t_end = time.monotonic() + 2.0
            while time.monotonic() < t_end:
                cam.read(0.05)
    finally:
        cam.close()


def test_exception_repeated_grab_failures_raise_a_glitch_does_not(fake, calib):
    cam = UvcCamera(UvcConfig(intrinsics_path=calib(), max_read_failures=3))
    with cam:
        dev = fake.made[0]
        dev.fail_next = 2  # two failures in a row: tolerated
        n0 = dev.frames_out
        _wait(lambda: dev.frames_out > n0 + 3)
        assert cam.read(1.0) is not None
        dev.fail_next = -1  # every grab fails, the device still "open"
        with pytest.raises(DeviceNotConnectedError, match="3 frame grabs in a row failed"):
            t_end = time.monotonic() + 2.0
            while time.monotonic() < t_end:
                cam.read(0.05)


def test_exception_device_that_does_not_open(fake, calib):
    fake.kw = {"present": False}
    cam = UvcCamera(UvcConfig(device=3, intrinsics_path=calib()))
    with pytest.raises(DeviceNotConnectedError, match=r"uvc camera 3: cannot open"):
        cam.open(_clock())
    assert fake.made[0].released and not cam.is_open


def test_exception_device_that_gives_no_first_frame(fake, calib):
    fake.kw = {"gated": True, "select_timeout_s": 0.05}
    cam = UvcCamera(UvcConfig(intrinsics_path=calib(), open_timeout_s=0.2, max_read_failures=100))
    with pytest.raises(DeviceNotConnectedError, match=r"no frame within 0.2 s"):
        cam.open(_clock())
    assert not cam.is_open
    _wait(lambda: fake.made[0].released)


def test_exception_read_before_open_and_after_close(fake, calib):
    cam = UvcCamera(UvcConfig(intrinsics_path=calib()))
    with pytest.raises(DeviceNotConnectedError, match="before open"):
        cam.read(0.01)
    with cam:
        assert cam.read(1.0) is not None
    cam.close()  # idempotent
    with pytest.raises(DeviceNotConnectedError, match="after close"):
        cam.read(0.01)
    cam.open(_clock())  # opens again
    try:
        assert cam.read(1.0).index == 0 and len(fake.made) == 2
    finally:
        cam.close()


def test_create_with_the_defaults_touches_no_device(monkeypatch):
    def boom(*a, **k):
        raise AssertionError("the factory opened the device")

    monkeypatch.setattr(cv2, "VideoCapture", boom)
    cam = CAMERA.create("uvc")
    assert isinstance(cam, CameraSource) and cam.config == UvcConfig() and cam.fps == 30.0 and cam.dropped == 0


@pytest.mark.parametrize("field, value", [("device", -1), ("device", ""), ("device", True), ("device", 1.5),
                                          ("width_px", 0), ("height_px", 2.5), ("fps", 0.0), ("mjpg", 1),
                                          ("api", "directshow"), ("open_timeout_s", 0), ("max_read_failures", 0),
                                          ("intrinsics_path", "")])
def test_exception_config(field, value):
    with pytest.raises(ConfigError, match=f"UvcConfig.{field}"):
        UvcConfig(**{field: value})


def test_config_digit_string_is_an_index():
    assert UvcConfig(device=" 1").device == 1 and UvcConfig(device="/dev/video1").device == "/dev/video1"
