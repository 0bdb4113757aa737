"""The serial EMG source against a fake device on a pseudo-terminal pair (os.openpty).

The source opens the pty's slave side by name, as it would open /dev/ttyUSB0; a thread on the master
side plays the device and writes protocol lines on its own (possibly drifting) clock.
"""

from __future__ import annotations

import math
import os
import threading
import time

import pytest

pytest.importorskip("serial")

from byogg.errors import ConfigError, DeviceNotConnectedError, InputError  # noqa: E402
from byogg.hw.emg.serial_line import DeviceClock, SerialEmg, SerialEmgConfig, parse_emg_line  # noqa: E402
from byogg.hw.sources import EMG, EmgSource  # noqa: E402


class FakeDevice:
    """Writes ``E`` lines every ``period_s`` on the master side of a pty (at most ``n`` lines, then quiet).

    The device clock runs at ``rate`` times the real one (``rate < 1``: slow) from ``start_ms``;
    ``extra(k)`` may return bytes to write before line ``k`` (malformed lines, comments).
    """

    def __init__(self, *, n: int, period_s: float = 0.002, rate: float = 1.0, start_ms: float = 5000.0,
                 extra=None) -> None:
        self.master, self.slave = os.openpty()
        self.port = os.ttyname(self.slave)
        self.n, self.period_s, self.rate, self.start_ms = n, period_s, rate, start_ms
        self.extra = extra or (lambda k: b"")
        self.written_at: list[float] = []  # time.monotonic() just after each sample line was written
        self._go = threading.Event()
        self._stop = threading.Event()
        self._closed = False
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def start(self) -> None:
        self._go.set()

    def _run(self) -> None:
        if not self._go.wait(timeout=5.0):
            return
        t0 = time.monotonic()
        for k in range(self.n):
            due = t0 + k * self.period_s
            while (now := time.monotonic()) < due and not self._stop.is_set():
                time.sleep(min(due - now, 0.001))
            if self._stop.is_set():
                return
            device_ms = self.start_ms + (now - t0) * 1000.0 * self.rate
            line = self.extra(k) + f"E {device_ms:.3f} {k / 100:.2f} {k % 7}\n".encode()
            try:
                os.write(self.master, line)
            except OSError:
                return
            self.written_at.append(time.monotonic())

    def close(self) -> None:
        if self._closed:
            return
        self._closed = True
        self._stop.set()
        self._go.set()
        self._thread.join(timeout=2.0)
        for fd in (self.master, self.slave):
            try:
                os.close(fd)
            except OSError:
                pass


@pytest.fixture()
def device():
    made = []

    def make(**kw):
        d = FakeDevice(**kw)
        made.append(d)
        return d

    yield make
    for d in made:
        d.close()


def _collect(src, n, timeout_s=5.0):
    out = []
    deadline = time.monotonic() + timeout_s
    while len(out) < n and time.monotonic() < deadline:
        out.extend(src.read())
        time.sleep(0.01)
    return out


def _read_until_raises(src, timeout_s=3.0):
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        src.read()
        time.sleep(0.01)
    raise AssertionError("the source did not fail")


def test_parse_emg_line():
    assert parse_emg_line(b"E 1500 0.25 3") == (1.5, 0.25, 3.0)
    assert parse_emg_line(b"E 0.5 -1e-3 2.5\r") == (0.0005, -0.001, 2.5)
    assert parse_emg_line(b"# firmware 1.2") is None and parse_emg_line(b"  ") is None
    for bad in (b"E 1 2", b"X 1 2 3", b"E 1 2 3 4", b"E a 2 3", b"E -1 2 3", b"E 1 nan 3", b"\xff\xfe"):
        with pytest.raises(InputError, match="serial EMG line"):
            parse_emg_line(bad)


def test_device_clock_by_hand():
    dc = DeviceClock(window_s=1.0)
    assert dc.map(0.0, 10.5) == 10.5  # anchored by the first arrival: offset 10.5
    assert dc.map(0.1, 10.55) == pytest.approx(10.55)  # arrived sooner than mapped: offset 10.45
    assert dc.map(0.2, 10.9) == pytest.approx(10.65)  # late arrival, mapped by the offset
    assert dc.offset_s == pytest.approx(10.45)
    assert dc.map(1.6, 12.1) == pytest.approx(12.1)  # 10.45 left the window (arrived > 1 s ago): 10.5
    assert dc.offset_s == pytest.approx(10.5)
    with pytest.raises(InputError, match="restart"):
        dc.map(1.5, 12.2)


def test_device_clock_estimates_drift():
    dc = DeviceClock(window_s=1.0)
    times = [dc.map(0.99 * 0.01 * k, 100.0 + 0.01 * k + 0.001 * (k % 3)) for k in range(400)]  # 1 % slow
    assert all(b >= a for a, b in zip(times, times[1:], strict=False))
    assert dc.drift_ppm == pytest.approx(10_000, rel=0.05)


def test_smoke_created_from_the_registry_without_opening_the_port():
    src = EMG.create("serial")  # /dev/ttyUSB0 is not touched until open()
    assert isinstance(src, EmgSource)
    with pytest.raises(DeviceNotConnectedError, match="closed"):
        src.read()
    with pytest.raises(DeviceNotConnectedError, match="cannot open port '/no/such/tty'"):
        SerialEmg(SerialEmgConfig(port="/no/such/tty")).open(time.monotonic)
    with pytest.raises(ConfigError, match="clock_window_s"):
        SerialEmgConfig(clock_window_s=0.0)


def test_every_sample_arrives_once_in_order_on_the_session_clock(device):
    dev = device(n=300, extra=lambda k: b"# hello\n" if k == 0 else (b"\n" if k == 5 else b""))
    src = SerialEmg(SerialEmgConfig(port=dev.port))
    src.open(time.monotonic)
    dev.start()
    got = _collect(src, 300)
    src.close()
    assert [round(s.open * 100) for s in got] == list(range(300)) and [s.close for s in got[:8]] == [
        0, 1, 2, 3, 4, 5, 6, 0]
    assert src.malformed == 0
    t = [s.t_s for s in got]
    assert all(b >= a for a, b in zip(t, t[1:], strict=False))
    # on the session clock, close to when the line was written: the device stamps it just before
    # writing; a mapped time can pass the write only by the fastest arrival's latency, and precede it
    # by the time the fake device's thread waited between its write and noting the time
    err_ms = sorted(1000 * (ts - w) for ts, w in zip(t, dev.written_at, strict=True))
    assert err_ms[-1] < 10.0 and err_ms[0] > -50.0 and abs(err_ms[150]) < 2.0
    assert abs(src.device_clock.drift_ppm) < 1000


def test_malformed_lines_are_counted_skipped_and_limited(device):
    dev = device(n=50, extra=lambda k: b"E 1 2\n" if k in (3, 4, 20) else (b"x" * 300 if k == 30 else b""))
    src = SerialEmg(SerialEmgConfig(port=dev.port))
    src.open(time.monotonic)
    dev.start()
    got = _collect(src, 49)  # the line after the 300 garbage bytes is lost with them
    src.close()
    assert src.malformed == 4 and len(got) == 49
    assert 30 not in [round(s.open * 100) for s in got]

    dev2 = device(n=100, extra=lambda k: b"garbage\n" if k % 2 else b"")
    src2 = SerialEmg(SerialEmgConfig(port=dev2.port, max_malformed_lines=5))
    src2.open(time.monotonic)
    dev2.start()
    with pytest.raises(InputError, match=r"6 malformed ones .*wrong baud rate"):
        _read_until_raises(src2)
    src2.close()


def test_a_drifting_device_clock_fails(device):
    dev = device(n=2000, period_s=0.002, rate=0.98)  # 2 % slow
    src = SerialEmg(SerialEmgConfig(port=dev.port, clock_window_s=0.1, max_drift_ppm=5000))
    src.open(time.monotonic)
    dev.start()
    t0 = time.monotonic()
    with pytest.raises(InputError, match=r"within 5000 ppm .* got \+\d+ ppm"):
        _read_until_raises(src)
    assert time.monotonic() - t0 < 1.5
    assert 12_000 < src.device_clock.drift_ppm < 30_000
    src.close()


def test_a_vanished_device_and_a_silent_one_are_lost(device):
    dev = device(n=20)
    src = SerialEmg(SerialEmgConfig(port=dev.port, stall_s=0.3))
    src.open(time.monotonic)
    dev.start()
    assert len(_collect(src, 20)) == 20
    t_last = time.monotonic()
    with pytest.raises(DeviceNotConnectedError, match=r"got none for 0\.3\d s"):
        _read_until_raises(src)  # the device went quiet after 20 lines
    assert 0.25 < time.monotonic() - t_last < 1.0
    src.close()

    dev2 = device(n=10_000)
    src2 = SerialEmg(SerialEmgConfig(port=dev2.port))
    src2.open(time.monotonic)
    dev2.start()
    _collect(src2, 10)
    dev2.close()  # unplugged
    with pytest.raises(DeviceNotConnectedError, match="reading"):
        _read_until_raises(src2)
    src2.close()
    src2.close()  # idempotent
    assert math.isfinite(src2.device_clock.offset_s)
