"""The ``folder`` camera and the ``csv`` EMG source: a recording played on the session clock."""

from __future__ import annotations

import json
import time

import numpy as np
import pytest

import byogg.live.sources  # noqa: F401  (registers folder and csv)
from byogg.errors import ConfigError, DeviceNotConnectedError, SequenceError
from byogg.hw.sources import CAMERA, EMG, CameraSource, EmgSource
from byogg.io.sequence import open_sequence, write_emg_csv
from byogg.live.sources import CsvEmg, CsvEmgConfig, FolderCamera, FolderCameraConfig


class Clock:
    """A session clock the test moves by hand."""

    def __init__(self, t_s: float = 0.0) -> None:
        self.t_s = t_s

    def __call__(self) -> float:
        return self.t_s


def test_registered_and_the_protocols(small_seq):
    cam = CAMERA.create("folder", path=str(small_seq))
    emg = EMG.create("csv", path="emg.csv")
    assert isinstance(cam, CameraSource) and isinstance(emg, EmgSource)
    assert cam.intrinsics is None and not cam.exhausted  # known once open
    with pytest.raises(ConfigError, match="FolderCameraConfig.time_origin: expected one of"):
        FolderCameraConfig(path="x", time_origin="later")
    with pytest.raises(ConfigError, match="CsvEmgConfig.path: expected a path, got ''"):
        CsvEmgConfig(path="")


def test_the_newest_frame_due_and_the_dropped_ones_counted(small_seq):
    clock = Clock(10.0)
    cam = FolderCamera(FolderCameraConfig(path=str(small_seq)))
    with pytest.raises(DeviceNotConnectedError, match="read\\(\\) before open\\(\\)"):
        cam.read(0.0)
    cam.open(clock)  # the folder's time 0 plays at 10.0; frame i at 10 + i / 30
    assert cam.fps == 30.0 and cam.intrinsics.size_wh == (64, 48)
    f = cam.read(0.0)
    assert f.index == 0 and f.timestamp_s == 10.0 and f.depth_sensor_m is not None
    assert cam.read(0.0) is None  # nothing new is due
    clock.t_s = 10.0 + 3.5 / 30
    f = cam.read(0.0)
    assert f.index == 3 and f.timestamp_s == pytest.approx(10.0 + 3 / 30) and cam.dropped == 2
    np.testing.assert_array_equal(f.image_rgb_u8, open_sequence(small_seq).frame(3).image_rgb_u8)
    clock.t_s = 100.0
    f = cam.read(0.0)
    assert f.index == 7 and cam.dropped == 5 and cam.exhausted  # the last frame is never dropped
    t = time.monotonic()
    assert cam.read(5.0) is None and time.monotonic() - t < 0.1  # at the end: at once
    cam.close()
    assert cam.dropped == 5


def test_the_recorded_timestamps_and_the_clock_origin(small_seq):
    meta = json.loads((small_seq / "meta.json").read_text())
    ts = [0.2, 0.25, 0.4, 0.41, 0.5, 0.7, 0.71, 0.9]
    (small_seq / "meta.json").write_text(json.dumps({**meta, "timestamps": ts}))
    clock = Clock(0.3)
    cam = FolderCamera(FolderCameraConfig(path=str(small_seq), time_origin="clock", depth=False))
    cam.open(clock)  # recorded times are session times
    f = cam.read(0.0)
    assert (f.index, f.timestamp_s, f.depth_sensor_m) == (1, 0.25, None) and cam.dropped == 1
    clock.t_s = 0.405
    assert cam.read(0.0).timestamp_s == 0.4


def test_a_read_waits_for_the_next_frame_up_to_its_timeout(small_seq):
    cam = FolderCamera(FolderCameraConfig(path=str(small_seq)))
    cam.open(time.monotonic)  # real time
    assert cam.read(0.0).index == 0
    t = time.monotonic()
    f = cam.read(1.0)  # frame 1 comes due 1/30 s after the open
    assert f.index == 1 and time.monotonic() - t < 0.5
    still = Clock(0.0)
    cam2 = FolderCamera(FolderCameraConfig(path=str(small_seq)))
    cam2.open(still)
    cam2.read(0.0)
    t = time.monotonic()
    assert cam2.read(0.05) is None  # a clock that stands still: after timeout_s of real time
    assert 0.04 < time.monotonic() - t < 0.5


def test_every_frame_in_order_when_not_realtime(small_seq):
    clock = Clock(5.0)
    cam = FolderCamera(FolderCameraConfig(path=str(small_seq), realtime=False))
    cam.open(clock)
    got = []
    while (f := cam.read(0.0)) is not None:
        got.append((f.index, f.timestamp_s))
        clock.t_s += 0.001
    assert [i for i, _ in got] == list(range(8)) and got[1][1] == pytest.approx(5.001) and cam.dropped == 0
    assert cam.exhausted


def test_a_bad_folder_is_named_at_open(tmp_path):
    (tmp_path / "empty").mkdir()
    with pytest.raises(SequenceError, match="missing rgb/"):
        FolderCamera(FolderCameraConfig(path=str(tmp_path / "empty"))).open(Clock())


def test_csv_emg_gives_every_sample_due(tmp_path):
    rows = np.array([[0.0, 0.1, 0.2], [0.01, 0.3, 0.4], [0.02, 3.0, 3.0], [0.5, 0.0, 0.0]])
    write_emg_csv(tmp_path / "emg.csv", rows)
    clock = Clock(2.0)
    emg = CsvEmg(CsvEmgConfig(path=str(tmp_path)))  # a folder holding emg.csv
    with pytest.raises(DeviceNotConnectedError):
        emg.read()
    emg.open(clock)
    first = emg.read()
    assert [(s.t_s, s.open, s.close) for s in first] == [(2.0, 0.1, 0.2)]
    clock.t_s = 2.015
    assert [s.open for s in emg.read()] == [0.3] and emg.read() == []
    clock.t_s = 3.0
    assert [s.t_s for s in emg.read()] == [pytest.approx(2.02), pytest.approx(2.5)] and emg.exhausted
    emg.close()
    emg = CsvEmg(CsvEmgConfig(path=str(tmp_path / "emg.csv"), time_origin="clock"))
    emg.open(Clock(0.015))
    assert [s.t_s for s in emg.read()] == [0.0, 0.01]


def test_a_bad_csv_is_named_at_open(tmp_path):
    (tmp_path / "emg.csv").write_text("t,o,c\n")
    with pytest.raises(SequenceError, match="expected the header 't_s,open,close'"):
        CsvEmg(CsvEmgConfig(path=str(tmp_path / "emg.csv"))).open(Clock())
