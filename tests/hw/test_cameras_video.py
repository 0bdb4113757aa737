"""The ``video`` camera on a real small file (MJPG ``.avi`` written with ``cv2.VideoWriter``), both modes.

Frame ``k`` of the file is grey ``20 + 10 k`` in its top half (so a decoded frame tells its position
within the JPEG error) and pure blue in its bottom half (so the channel order is checked).
"""

from __future__ import annotations

import time

import cv2
import numpy as np
import pytest

from byogg.errors import CalibrationError, ConfigError, DeviceNotConnectedError, InputError
from byogg.hw.cameras.video import VideoCamera, VideoConfig
from byogg.hw.sources import CAMERA, CameraSource

N_FRAMES, FPS, W, H = 20, 50.0, 64, 48


@pytest.fixture(scope="module")
def video(tmp_path_factory):
    d = tmp_path_factory.mktemp("video")
    path = d / "clip.avi"
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"MJPG"), FPS, (W, H))
    assert writer.isOpened()
    for k in range(N_FRAMES):
        bgr = np.zeros((H, W, 3), np.uint8)
        bgr[: H // 2] = 20 + 10 * k
        bgr[H // 2 :] = (255, 0, 0)  # BGR blue
        writer.write(bgr)
    writer.release()
    (d / "intrinsics.txt").write_text(f"55 55 {W / 2} {H / 2}\n{W} {H}\n")
    return path


def _position(frame):
    return (float(np.median(frame.image_rgb_u8[4 : H // 2 - 4])) - 20.0) / 10.0


def _check_content(frame):
    assert abs(_position(frame) - frame.index) < 0.3, (frame.index, _position(frame))
    r, g, b = (int(v) for v in np.median(frame.image_rgb_u8[H // 2 + 4 :], axis=(0, 1)))
    assert b > 200 and r < 40 and g < 40  # blue in RGB order


def test_smoke_every_frame_in_order_when_not_realtime(video):
    cam = CAMERA.create("video", path=str(video), realtime=False)
    assert isinstance(cam, CameraSource) and not cam.exhausted
    t0 = time.monotonic()
    clock = lambda: 7.0 + time.monotonic() - t0  # noqa: E731
    cam.open(clock)
    assert cam.fps == FPS and cam.intrinsics.size_wh == (W, H) and cam.intrinsics.fx == 55.0
    frames = []
    while (f := cam.read(0.0)) is not None:  # a zero timeout: every frame is there when asked
        frames.append(f)
    assert [f.index for f in frames] == list(range(N_FRAMES)) and cam.dropped == 0
    for f in frames:
        _check_content(f)
        assert f.image_rgb_u8.shape == (H, W, 3) and f.depth_sensor_m is None
    ts = [f.timestamp_s for f in frames]
    assert ts == sorted(ts) and ts[0] >= 7.0 and ts[-1] <= clock()
    assert cam.exhausted and cam.read(1.0) is None  # at once, every time
    cam.close()
    assert cam.exhausted


def test_feature_realtime_releases_at_the_file_rate_and_counts_drops(video):
    cam = VideoCamera(VideoConfig(path=str(video)))
    t_open = time.monotonic()
    cam.open(time.monotonic)
    frames = []
    try:
        while not cam.exhausted:
            f = cam.read(0.5)
            if f is not None:
                frames.append(f)
                assert f.timestamp_s <= time.monotonic()
            time.sleep(0.07)  # a reader slower than 50 fps: about 3 of every 4 frames dropped
            assert time.monotonic() - t_open < 3.0
    finally:
        cam.close()
    idx = [f.index for f in frames]
    assert idx == sorted(set(idx)) and idx[0] == 0
    assert cam.dropped == sum(b - a - 1 for a, b in zip(idx, idx[1:], strict=False)) + (N_FRAMES - 1 - idx[-1])
    assert len(frames) + cam.dropped == N_FRAMES and cam.dropped >= N_FRAMES // 2
    offsets = [f.timestamp_s - f.index / FPS for f in frames]  # frame k at t_open + k / fps
    np.testing.assert_allclose(offsets, offsets[0], atol=1e-9)
    assert t_open <= offsets[0] < t_open + 0.5
    for f in frames:
        _check_content(f)
    assert cam.exhausted  # still after close


def test_feature_realtime_waits_for_the_next_frame(video):
    with VideoCamera(VideoConfig(path=str(video))) as cam:
        f0 = cam.read(1.0)
        f1 = cam.read(1.0)  # not released yet when asked: read waits for it
        t = time.monotonic()
        assert f0.index == 0 and f1.index == 1 and t >= f1.timestamp_s
        assert abs((f1.timestamp_s - f0.timestamp_s) - 1.0 / FPS) < 1e-9
        assert cam.dropped == 0
    assert not cam.exhausted  # closed before the end


def test_feature_fps_override(video):
    cam = VideoCamera(VideoConfig(path=str(video), fps=100.0))
    with cam:
        f0, f1 = cam.read(1.0), cam.read(1.0)
        assert cam.fps == 100.0 and abs((f1.timestamp_s - f0.timestamp_s) - 0.01) < 1e-9


@pytest.mark.parametrize("realtime", [True, False])
def test_exception_intrinsics_for_another_size(video, tmp_path, realtime):
    k = tmp_path / "k.txt"
    k.write_text("500 500 320 240\n640 480\n")
    cam = VideoCamera(VideoConfig(path=str(video), intrinsics_path=str(k), realtime=realtime))
    with pytest.raises(CalibrationError, match=rf"for 640x480 images but video {video} delivers {W}x{H} frames"):
        cam.open(time.monotonic)
    with pytest.raises(DeviceNotConnectedError, match="before open"):
        cam.read(0.01)


@pytest.mark.parametrize("realtime", [True, False])
def test_exception_missing_or_unreadable_files(tmp_path, realtime):
    (tmp_path / "intrinsics.txt").write_text("55 55 32 24\n")
    with pytest.raises(InputError, match="video file not found"):
        VideoCamera(VideoConfig(path=str(tmp_path / "none.avi"), realtime=realtime)).open(time.monotonic)
    junk = tmp_path / "junk.avi"
    junk.write_bytes(b"not a video" * 10)
    with pytest.raises(InputError, match=str(junk)):
        VideoCamera(VideoConfig(path=str(junk), realtime=realtime)).open(time.monotonic)
    with pytest.raises(CalibrationError, match="intrinsics file not found"):
        VideoCamera(VideoConfig(path=str(junk), intrinsics_path=str(tmp_path / "k.txt"))).open(time.monotonic)


def test_create_with_the_defaults_opens_nothing():
    cam = CAMERA.create("video")
    assert cam.config == VideoConfig() and cam.intrinsics is None and not cam.exhausted
    assert str(cam.config.intrinsics_file) == "intrinsics.txt"


@pytest.mark.parametrize("field, value", [("path", ""), ("intrinsics_path", ""), ("realtime", "no"),
                                          ("fps", 0.0), ("fps", float("nan"))])
def test_exception_config(field, value):
    with pytest.raises(ConfigError, match=f"VideoConfig.{field}"):
        VideoConfig(**{field: value})
