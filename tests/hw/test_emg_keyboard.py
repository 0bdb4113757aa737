"""The keyboard EMG source: presses fed through a pipe (and a FIFO), the real trigger detectors firing."""

from __future__ import annotations

import io
import os
import time

import pytest

from byogg.control import CoContractionDetector
from byogg.control.emg import CoContractionConfig, OpenHoldConfig, OpenHoldDetector
from byogg.errors import ConfigError, DeviceNotConnectedError
from byogg.hw.emg.keyboard import KeyboardEmg, KeyboardEmgConfig
from byogg.hw.sources import EMG, EmgSample, EmgSource


class ManualClock:
    def __init__(self, t_s: float = 0.0) -> None:
        self.t_s = t_s

    def __call__(self) -> float:
        return self.t_s


def _wait(predicate, timeout_s: float = 2.0) -> None:
    deadline = time.monotonic() + timeout_s
    while not predicate():
        assert time.monotonic() < deadline, "timed out"
        time.sleep(0.005)


@pytest.fixture()
def pipe():
    r, w = os.pipe()
    reader = os.fdopen(r, "rb", buffering=0)
    yield reader, w
    reader.close()
    try:
        os.close(w)
    except OSError:
        pass


def test_the_defaults_fire_the_default_triggers():
    c = KeyboardEmgConfig()
    assert c.press_level > CoContractionConfig().threshold_norm > c.rest_level
    assert c.press_level > OpenHoldConfig().threshold_norm and c.press_s > OpenHoldConfig().hold_s


def test_smoke_created_from_the_registry_without_touching_stdin():
    src = EMG.create("keyboard")
    assert isinstance(src, EmgSource)
    with pytest.raises(DeviceNotConnectedError, match="closed"):
        src.read()


def test_feature_a_press_is_press_s_of_press_level_on_the_rate_grid(pipe):
    reader, w = pipe
    clock = ManualClock(10.0)
    src = KeyboardEmg(KeyboardEmgConfig(rate_hz=100.0), stream=reader)
    src.open(clock)
    clock.t_s = 11.0
    rest = src.read()
    assert len(rest) == 101 and rest[0].t_s == 10.0 and rest[-1].t_s == pytest.approx(11.0)
    assert all(s.open == s.close == 0.1 for s in rest)
    os.write(w, b"\n")
    _wait(lambda: src.presses == 1)  # stamped at 11.0 by the reader thread
    clock.t_s = 12.0
    after = src.read()
    assert len(after) == 100 and after[0].t_s == pytest.approx(11.01)
    high = [s for s in after if s.open == s.close == 3.0]
    assert [round(s.t_s, 2) for s in high] == [round(11.01 + 0.01 * i, 2) for i in range(59)]  # [11.0, 11.6)
    assert all(s.open == s.close == 0.1 for s in after[59:])
    assert src.read() == []  # nothing new at the same time
    src.close()
    src.close()  # idempotent


def test_the_real_cocontraction_detector_fires_once_per_press(pipe):
    reader, w = pipe
    det, hold = CoContractionDetector(), OpenHoldDetector()
    fired: list[float] = []
    held: list[float] = []
    pressed_at: list[float] = []
    schedule_s = [0.3, 1.7]  # after the start; 1.4 s apart: past the press (0.6 s) and the refractory (1 s)
    with KeyboardEmg(KeyboardEmgConfig(rate_hz=200.0), stream=reader) as src:
        t_start = time.monotonic()
        while time.monotonic() < t_start + 2.6:
            if len(pressed_at) < len(schedule_s) and time.monotonic() > t_start + schedule_s[len(pressed_at)]:
                pressed_at.append(time.monotonic())
                os.write(w, b"\n")
            for s in src.read():
                assert isinstance(s, EmgSample)
                if det.update(s.t_s, s.open, s.close):
                    fired.append(s.t_s)
                if hold.update(s.t_s, s.open, s.close):
                    held.append(s.t_s)
            time.sleep(0.01)
    assert len(fired) == 2 and len(held) == 2
    for t_fire, t_press in zip(fired, pressed_at, strict=True):
        assert 0.0 <= t_fire - t_press < 0.1  # within a poll of the reader and a sample
    for t_hold, t_fire in zip(held, fired, strict=True):
        assert t_hold - t_fire == pytest.approx(0.5, abs=0.011)


def test_end_of_input_is_no_more_presses_not_an_error(pipe):
    reader, w = pipe
    clock = ManualClock()
    src = KeyboardEmg(stream=reader)
    src.open(clock)
    os.write(w, b"\n\n")
    os.close(w)
    _wait(lambda: src._thread is not None and not src._thread.is_alive())
    assert src.presses == 2
    clock.t_s = 1.0
    samples = src.read()
    assert len(samples) == 101  # both presses stamped at 0.0, before any sample was read: [0.0, 0.6) high
    assert all(s.open == 3.0 for s in samples[:60]) and all(s.open == 0.1 for s in samples[60:])
    src.close()


def test_a_fifo_keeps_reading_after_its_writer_closes(tmp_path):
    fifo = tmp_path / "trigger"
    os.mkfifo(fifo)
    src = KeyboardEmg(KeyboardEmgConfig(input_path=str(fifo)))
    src.open(ManualClock())
    for n in (1, 2):
        fd = os.open(fifo, os.O_WRONLY | os.O_NONBLOCK)  # `echo > trigger`
        os.write(fd, b"\n")
        os.close(fd)
        _wait(lambda n=n: src.presses == n)
    assert src._thread.is_alive()
    src.close()
    assert src._thread is None


def test_exception_read_errors_and_bad_config():
    class Broken(io.RawIOBase):
        def readline(self, size=-1):
            raise OSError("terminal gone")

    src = KeyboardEmg(stream=Broken())
    src.open(ManualClock())
    _wait(lambda: not src._thread.is_alive())
    with pytest.raises(DeviceNotConnectedError, match="terminal gone"):
        src.read()
    src.close()
    with pytest.raises(DeviceNotConnectedError, match="input_path"):
        KeyboardEmg(KeyboardEmgConfig(input_path="/no/such/fifo")).open(ManualClock())
    with pytest.raises(ConfigError, match="press_level"):
        KeyboardEmgConfig(press_level=0.05)
    with pytest.raises(ConfigError, match="rate_hz"):
        KeyboardEmgConfig(rate_hz=0)


def test_close_stops_the_reader_promptly(pipe):
    reader, _w = pipe
    src = KeyboardEmg(stream=reader)
    src.open(time.monotonic)
    thread = src._thread
    t0 = time.monotonic()
    src.close()
    assert not thread.is_alive() and time.monotonic() - t0 < 0.5
