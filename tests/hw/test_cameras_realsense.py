"""The ``realsense`` camera against a fake ``pyrealsense2`` module (in ``sys.modules``).

The fake has the classes and methods of pyrealsense2's documented API that the source uses:
``stream.color/depth``, ``format.rgb8/z16``, ``config.enable_stream/enable_device``,
``pipeline.start/stop/try_wait_for_frames``, the pipeline profile's ``get_stream(...)
.as_video_stream_profile().get_intrinsics()`` (fx, fy, ppx, ppy, width, height) and
``get_device().first_depth_sensor().get_depth_scale()``, ``align(stream.color).process(frameset)``,
and frames with ``get_data``, ``get_frame_number``, ``get_timestamp`` (milliseconds) and
``get_frame_timestamp_domain`` (a member of ``timestamp_domain``: ``hardware_clock``, ``system_time``,
``global_time``; in ``global_time`` the timestamp is on the host's system clock, ``time.time``) and
truthiness. A real D400 gives ``global_time`` by default; so does the fake, with each frame captured
``rs.latency_s`` before the SDK hands it over (``rs.stamp`` makes the timestamps). Like the SDK, a stream's frames
share one buffer that the next frame overwrites, and the depth stream has its own size until it
is aligned to colour. Frames come out when the test lets them (gated), so drops are exact.
"""

from __future__ import annotations

import sys
import threading
import time
import types

import numpy as np
import pytest

from byogg.errors import CalibrationError, ConfigError, DeviceNotConnectedError, MissingDependencyError
from byogg.hw.cameras._device_time import SystemTimeMap
from byogg.hw.cameras.realsense import RealsenseCamera, RealsenseConfig
from byogg.hw.sources import CAMERA, CameraSource

COLOR_WH = (64, 48)
DEPTH_WH = (32, 24)
SCALE_M = 0.00025  # metres per z16 count (a D405-like scale; D435: 0.001)


def make_fake_rs(*, present=True, color_wh=COLOR_WH, intr_wh=COLOR_WH, scale=SCALE_M):
    """A fake ``pyrealsense2`` module; ``rs.log`` records the calls, ``rs.pipes`` the pipelines."""
    rs = types.ModuleType("pyrealsense2")
    rs.log, rs.pipes = [], []
    rs.latency_s = 0.020
    rs.domain = "global_time"
    rs.stamp = lambda n: (time.time() - rs.latency_s) * 1000.0  # frame n's timestamp (ms) in rs.domain

    class _domain:
        def __init__(self, name):
            self.name = name

        def __repr__(self):
            return f"timestamp_domain.{self.name}"

    class timestamp_domain:  # noqa: N801
        hardware_clock = _domain("hardware_clock")
        system_time = _domain("system_time")
        global_time = _domain("global_time")

    class stream:  # noqa: N801 - the SDK's names
        color = "stream.color"
        depth = "stream.depth"

    class format:  # noqa: N801, A001
        rgb8 = "format.rgb8"
        z16 = "format.z16"

    class intrinsics:  # noqa: N801
        def __init__(self, w, h):
            self.width, self.height = w, h
            self.fx, self.fy, self.ppx, self.ppy = 60.0, 61.0, w / 2 - 0.25, h / 2 + 0.5

    class video_stream_profile:  # noqa: N801
        def __init__(self, w, h):
            self._w, self._h = w, h

        def get_intrinsics(self):
            return intrinsics(self._w, self._h)

    class stream_profile:  # noqa: N801
        def __init__(self, w, h):
            self._w, self._h = w, h

        def as_video_stream_profile(self):
            return video_stream_profile(self._w, self._h)

    class depth_sensor:  # noqa: N801
        def get_depth_scale(self):
            return scale

    class device:  # noqa: N801
        def first_depth_sensor(self):
            return depth_sensor()

    class pipeline_profile:  # noqa: N801
        def __init__(self, streams):
            self._streams = streams

        def get_stream(self, s):
            if s not in self._streams:
                raise RuntimeError(f"profile does not contain the requested stream {s}")
            w, h = intr_wh if s == stream.color else self._streams[s][:2]
            return stream_profile(w, h)

        def get_device(self):
            return device()

    class config:  # noqa: N801
        def __init__(self):
            self.streams, self.serial = {}, None

        def enable_stream(self, s, width, height, fmt, framerate):
            rs.log.append(("enable_stream", s, width, height, fmt, framerate))
            self.streams[s] = (width, height, fmt, framerate)

        def enable_device(self, serial):
            rs.log.append(("enable_device", serial))
            self.serial = serial

    class frame:  # noqa: N801
        def __init__(self, buf, number, timestamp_ms=0.0, domain=None):
            self._buf, self._number = buf, number
            self._ts, self._domain = timestamp_ms, domain or timestamp_domain.hardware_clock

        def __bool__(self):
            return self._buf is not None

        def get_data(self):
            return memoryview(self._buf)

        def get_frame_number(self):
            return self._number

        def get_timestamp(self):
            return self._ts

        def get_frame_timestamp_domain(self):
            return self._domain

    class frameset:  # noqa: N801
        def __init__(self, color, depth, aligned=False):
            self._color, self._depth, self.aligned = color, depth, aligned

        def get_color_frame(self):
            return self._color

        def get_depth_frame(self):
            return self._depth if self._depth is not None else frame(None, -1)

    class align:  # noqa: N801
        def __init__(self, align_to):
            rs.log.append(("align", align_to))
            assert align_to == stream.color

        def process(self, fs):
            d = fs.get_depth_frame()
            if not d:
                return frameset(fs.get_color_frame(), None, True)
            src = np.asarray(d.get_data())
            h, w = fs.get_color_frame()._buf.shape[:2]
            rows = np.arange(h) * src.shape[0] // h
            cols = np.arange(w) * src.shape[1] // w
            return frameset(fs.get_color_frame(), frame(src[rows][:, cols].copy(), d._number, d._ts, d._domain), True)

    class pipeline:  # noqa: N801
        def __init__(self):
            self.started = self.stopped = False
            self.gate = threading.Semaphore(0)
            self.number = 0
            self.calls = 0  # try_wait_for_frames calls started
            self.error = None
            self.streams = {}
            rs.pipes.append(self)

        def start(self, cfg):
            if not present:
                raise RuntimeError("No device connected")
            self.started, self.streams = True, dict(cfg.streams)
            cw, ch = color_wh
            self.color_buf = np.zeros((ch, cw, 3), np.uint8)  # reused for every frame, as the SDK does
            if stream.depth in self.streams:
                dw, dh = self.streams[stream.depth][:2]
                self.depth_buf = np.zeros((dh, dw), np.uint16)
            return pipeline_profile(self.streams)

        def stop(self):
            if not self.started:
                raise RuntimeError("stop() cannot be called before start()")
            self.started, self.stopped = False, True
            rs.log.append(("stop", threading.current_thread().name))

        def try_wait_for_frames(self, timeout_ms=5000):
            if not self.started:
                raise RuntimeError("wait_for_frames cannot be called before start()")
            self.calls += 1
            if not self.gate.acquire(timeout=timeout_ms / 1000.0):
                return False, frameset(frame(None, -1), None)
            if self.error is not None:
                raise self.error
            n = self.number
            self.number += 1
            self.color_buf[...] = (n % 256, 100, 200)  # R holds the frame number
            ts, dom = rs.stamp(n), getattr(timestamp_domain, rs.domain)
            depth = None
            if stream.depth in self.streams:
                self.depth_buf[...] = 4000  # 1 m at SCALE_M
                self.depth_buf[0, :] = 0  # a row without values
                depth = frame(self.depth_buf, n, ts, dom)
            return True, frameset(frame(self.color_buf, n, ts, dom), depth)

        def wait_for_frames(self, timeout_ms=5000):
            ok, fs = self.try_wait_for_frames(timeout_ms)
            if not ok:
                raise RuntimeError(f"Frame didn't arrive within {timeout_ms}")
            return fs

        def let_out(self, n=1):
            for _ in range(n):
                self.gate.release()

    for cls in (stream, format, timestamp_domain, intrinsics, video_stream_profile, stream_profile, depth_sensor, device,
                pipeline_profile, config, frame, frameset, align, pipeline):
        setattr(rs, cls.__name__, cls)
    return rs


def _wait(cond, timeout_s=2.0):
    t_end = time.monotonic() + timeout_s
    while not cond():
        assert time.monotonic() < t_end, "timed out waiting"
        time.sleep(0.002)


def _open(cam, rs, n_first=1, clock=time.monotonic):
    """Open ``cam`` (open waits for the first frameset: let it out once the pipeline exists)."""

    def first():
        _wait(lambda: rs.pipes and rs.pipes[-1].started)
        rs.pipes[-1].let_out(n_first)

    t = threading.Thread(target=first)
    t.start()
    try:
        cam.open(clock)
    finally:
        t.join()
    return rs.pipes[-1]


@pytest.fixture
def rs(monkeypatch):
    fake = make_fake_rs()
    monkeypatch.setitem(sys.modules, "pyrealsense2", fake)
    return fake


def test_smoke_colour_and_aligned_depth(rs):
    cam = CAMERA.create("realsense", serial="123456789", width_px=64, height_px=48, depth_width_px=32,
                        depth_height_px=24, fps=30)
    assert isinstance(cam, CameraSource) and cam.intrinsics is None
    t0 = time.monotonic()
    pipe = _open(cam, rs, clock=lambda: 50.0 + time.monotonic() - t0)
    try:
        assert ("enable_device", "123456789") in rs.log
        assert ("enable_stream", "stream.color", 64, 48, "format.rgb8", 30) in rs.log
        assert ("enable_stream", "stream.depth", 32, 24, "format.z16", 30) in rs.log
        assert ("align", "stream.color") in rs.log
        K = cam.intrinsics
        assert (K.fx, K.fy, K.cx, K.cy, K.width_px, K.height_px) == (60.0, 61.0, 31.75, 24.5, 64, 48)
        assert cam.fps == 30.0 and cam.depth_scale_m == SCALE_M
        f0 = cam.read(1.0)
        assert f0.index == 0 and f0.timestamp_s >= 50.0 - rs.latency_s - 0.002  # its capture time (below)
        assert cam.timestamp_domain == "global_time" and cam.timestamps_from == "device"
        assert f0.image_rgb_u8.shape == (48, 64, 3) and tuple(f0.image_rgb_u8[5, 5]) == (0, 100, 200)
        d = f0.depth_sensor_m
        assert d is not None and d.shape == (48, 64) and d.dtype == np.float32  # aligned to colour
        np.testing.assert_allclose(d[2:], 1.0, rtol=1e-6)  # 4000 counts x 0.00025 m
        assert (d[:2] == 0).all()  # no value stays 0
        pipe.let_out(1)
        _wait(lambda: pipe.calls == 3)
        f1 = cam.read(1.0)
        assert f1.index == 1 and f1.image_rgb_u8[5, 5, 0] == 1 and f1.timestamp_s > f0.timestamp_s
        assert f0.image_rgb_u8[5, 5, 0] == 0  # the first frame was copied out of the SDK's buffer
    finally:
        cam.close()
    assert pipe.stopped and rs.log[-1][1] != threading.current_thread().name  # stopped by the capture thread


def test_feature_colour_only(rs):
    cam = RealsenseCamera(RealsenseConfig(depth=False, width_px=64, height_px=48), rs)
    pipe = _open(cam, rs)
    try:
        assert "stream.depth" not in pipe.streams and not any(e[0] == "align" for e in rs.log)
        f = cam.read(1.0)
        assert f.depth_sensor_m is None and cam.depth_scale_m is None
        assert not any(e[0] == "enable_device" for e in rs.log)  # serial "" = the first device
    finally:
        cam.close()


def test_feature_newest_frameset_and_drop_count(rs):
    cam = RealsenseCamera(RealsenseConfig(width_px=64, height_px=48), rs)
    pipe = _open(cam, rs)
    try:
        assert cam.read(1.0).index == 0
        pipe.let_out(4)
        _wait(lambda: pipe.calls == 6)  # framesets 1..4 are in; the thread waits in the 6th call
        f = cam.read(1.0)
        assert f.index == 4 and cam.dropped == 3
        assert cam.read(0.05) is None  # nothing new: None, no error (the watchdog decides)
    finally:
        cam.close()


def test_exception_sdk_error_raises_on_the_next_read(rs):
    cam = RealsenseCamera(RealsenseConfig(width_px=64, height_px=48), rs)
    pipe = _open(cam, rs)
    try:
        assert cam.read(1.0) is not None
        pipe.error = RuntimeError("failed to read frame: device disconnected")
        pipe.let_out(1)
        with pytest.raises(DeviceNotConnectedError, match="device disconnected"):
            cam.read(1.0)
    finally:
        cam.close()


def test_exception_no_device(monkeypatch):
    rs = make_fake_rs(present=False)
    monkeypatch.setitem(sys.modules, "pyrealsense2", rs)
    cam = CAMERA.create("realsense")
    with pytest.raises(DeviceNotConnectedError, match=r"cannot start the pipeline \(No device connected\)"):
        cam.open(time.monotonic)
    assert not cam.is_open


def test_exception_intrinsics_that_do_not_match_the_frames():
    rs = make_fake_rs(intr_wh=(640, 480))
    cam = RealsenseCamera(RealsenseConfig(width_px=64, height_px=48), rs)
    with pytest.raises(CalibrationError, match=r"for 640x480 images but the colour frames are 64x48"):
        _open(cam, rs)
    assert not cam.is_open and rs.pipes[-1].stopped


def test_exception_no_first_frameset():
    rs = make_fake_rs()
    cam = RealsenseCamera(RealsenseConfig(open_timeout_s=0.15), rs)
    with pytest.raises(DeviceNotConnectedError, match="no frame within 0.15 s"):
        cam.open(time.monotonic)
    _wait(lambda: rs.pipes[-1].stopped)


def test_missing_extra_names_hw(monkeypatch):
    monkeypatch.setitem(sys.modules, "pyrealsense2", None)  # `import pyrealsense2` raises ImportError
    assert not CAMERA.available("realsense")
    with pytest.raises(MissingDependencyError, match=r"pip install 'byogg\[hw\]'"):
        CAMERA.create("realsense")


@pytest.mark.parametrize("field, value", [("serial", "12 34"), ("serial", 123), ("width_px", 0),
                                          ("depth_height_px", 5000), ("fps", 29.97), ("depth", "yes"),
                                          ("open_timeout_s", -1.0), ("timestamps", "device_clock")])
def test_exception_config(field, value):
    with pytest.raises(ConfigError, match=f"RealsenseConfig.{field}"):
        RealsenseConfig(**{field: value})


def _session_clock():
    t0 = time.monotonic()
    return lambda: 50.0 + time.monotonic() - t0


def _frames(cam, pipe, n, clock):
    """Let ``n`` framesets out one by one; each frame with the session clock just before it was let out and
    just after it was read."""
    out = []
    for _ in range(n):
        time.sleep(0.04)  # a camera's frame period: the captures are in order whatever their transport delay
        before = clock()
        pipe.let_out(1)
        f = cam.read(1.0)
        out.append((f, before, clock()))
    return out


def test_timestamps_global_time_are_the_capture_times(rs):
    """In the global time domain a frame's time is its capture on the session clock, whatever the transport
    delay (10 to 40 ms, at random), not its arrival."""
    session = _session_clock()
    captured, rng = {}, np.random.default_rng(0)

    def stamp(n):
        delay = rng.uniform(0.010, 0.040)
        captured[n] = session() - delay  # when the device took the frame, on the session clock
        return (time.time() - delay) * 1000.0  # what the SDK stamps it with: the host's system clock, ms

    rs.stamp = stamp
    cam = RealsenseCamera(RealsenseConfig(width_px=64, height_px=48), rs)
    pipe = _open(cam, rs, clock=session)
    try:
        f0 = cam.read(1.0)
        assert abs(f0.timestamp_s - captured[0]) < 0.002
        frames = _frames(cam, pipe, 15, session)
        for f, _before, after in frames:
            assert abs(f.timestamp_s - captured[f.index]) < 0.002, (f.index, f.timestamp_s - captured[f.index])
            assert after - f.timestamp_s > 0.009  # earlier than the read by at least the delay
        times = [f0.timestamp_s] + [f.timestamp_s for f, _, _ in frames]
        assert times == sorted(times)
        assert (cam.timestamp_domain, cam.timestamps_from, cam.timestamp_fallbacks) == ("global_time", "device", 0)
    finally:
        cam.close()


@pytest.mark.parametrize("domain", ["hardware_clock", "system_time"])
def test_timestamps_other_domains_are_the_arrival(rs, domain):
    """The device's own clock (or the driver's host time) is not the session's: a frame's time is its arrival."""
    session = _session_clock()
    rs.domain, rs.stamp = domain, lambda n: 12345.0 + 33.3 * n
    cam = RealsenseCamera(RealsenseConfig(width_px=64, height_px=48), rs)
    pipe = _open(cam, rs, clock=session)
    try:
        cam.read(1.0)
        for f, before, after in _frames(cam, pipe, 5, session):
            assert before <= f.timestamp_s <= after
        assert (cam.timestamp_domain, cam.timestamps_from) == (domain, "arrival")
    finally:
        cam.close()


def test_timestamps_not_believable_fall_back_to_the_arrival(rs):
    """A global time an hour off this host's clock (another host's, a stepped clock): arrival times, counted."""
    session = _session_clock()
    rs.stamp = lambda n: (time.time() + 3600.0) * 1000.0
    cam = RealsenseCamera(RealsenseConfig(width_px=64, height_px=48), rs)
    pipe = _open(cam, rs, clock=session)
    try:
        cam.read(1.0)
        for f, before, after in _frames(cam, pipe, 4, session):
            assert before <= f.timestamp_s <= after
        assert cam.timestamp_fallbacks == 5
    finally:
        cam.close()


def test_timestamps_arrival_when_asked(rs):
    session = _session_clock()
    cam = CAMERA.create("realsense", width_px=64, height_px=48, timestamps="arrival")
    pipe = _open(cam, rs, clock=session)
    try:
        cam.read(1.0)
        for f, before, after in _frames(cam, pipe, 3, session):
            assert before <= f.timestamp_s <= after
        assert cam.timestamps_from == "arrival" and cam.timestamp_domain == "global_time"
    finally:
        cam.close()


def test_system_time_map_ignores_preempted_reads_and_times_increase():
    """The offset from pairs of session-clock reads around the system clock (session = system - 1000 s): a pair
    5 ms apart (the thread was preempted between the reads, the system read 4 ms off) is not used; the median of
    the others is exact; times strictly increase."""
    triples = [(10.0, 1010.0, 10.0), (10.01, 1010.014, 10.015), (10.02, 1010.02, 10.02)]  # (before, system, after)
    session_reads = iter(v for b, _, a in triples for v in (b, a))
    system_reads = iter(sy for _, sy, _ in triples)
    m = SystemTimeMap(lambda: next(session_reads), system_clock=lambda: next(system_reads), n_estimate=2)
    assert m.map(1009.98, arrival_s=10.0) == pytest.approx(9.98)
    m.map(1009.99, arrival_s=10.016)  # the preempted pair: not used
    assert m.offset_s == pytest.approx(-1000.0, abs=1e-9) and len(m._samples) == 1
    assert m.map(1010.0, arrival_s=10.03) == pytest.approx(10.0)  # the third pair: two kept, the estimate is done
    assert 10.0 < m.map(1009.95, arrival_s=10.04) < 10.0 + 1e-12  # before the last capture: just after it
    assert m.offset_s == pytest.approx(-1000.0, abs=1e-9) and m.fallbacks == 0
