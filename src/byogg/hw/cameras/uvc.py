"""``uvc``: a USB (UVC) camera through OpenCV's :class:`cv2.VideoCapture`, by index or device path.

:meth:`UvcCamera.open` reads the intrinsics file first (a bad file fails before the device is
touched), opens the capture, asks for the FOURCC (MJPG when ``mjpg``), frame size and rate through
``CAP_PROP_*`` (the driver may give something else: what it reports is logged, the frame rate it
reports becomes :attr:`UvcCamera.fps`), and waits for the first frame, whose size must be the
intrinsics file's (:class:`~byogg.errors.CalibrationError` naming both sizes otherwise; a file
without a size line takes the frame's).

A capture thread then grabs continuously: each frame's ``timestamp_s`` is the session clock when
``grab()`` returned (before decoding), and only the newest frame is kept (the others are counted in
:attr:`~UvcCamera.dropped`); :meth:`~UvcCamera.read` converts it from BGR to RGB. A camera that
stops delivering makes ``read`` return None (the live loop's watchdog decides what a stall is); a
camera that fails (``max_read_failures`` failed grabs in a row, or ``isOpened()`` False) makes the
next ``read`` raise :class:`~byogg.errors.DeviceNotConnectedError`.
"""

from __future__ import annotations

import logging
import threading
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import cv2
import numpy as np

from byogg.errors import CalibrationError, DeviceNotConnectedError, InputError
from byogg.geometry.camera import Intrinsics
from byogg.hw.cameras._intrinsics import IntrinsicsFile, read_intrinsics_file
from byogg.hw.cameras._latest import Captured, Step, ThreadedCamera
from byogg.hw.sources import CAMERA
from byogg.types import RgbFrame
from byogg.validate import check_bool, check_int, check_one_of, check_range, fail

__all__ = ["UVC_APIS", "UvcCamera", "UvcConfig"]

logger = logging.getLogger(__name__)

UVC_APIS: dict[str, str] = {
    "any": "CAP_ANY",
    "v4l2": "CAP_V4L2",
    "dshow": "CAP_DSHOW",
    "msmf": "CAP_MSMF",
    "avfoundation": "CAP_AVFOUNDATION",
    "gstreamer": "CAP_GSTREAMER",
}
"""``UvcConfig.api`` -> the OpenCV capture backend constant (``any`` lets OpenCV choose)."""


def _fourcc_text(code: float) -> str:
    c = int(code)
    return "".join(chr((c >> (8 * i)) & 0xFF) for i in range(4)) if c > 0 else "?"


@dataclass(frozen=True, slots=True, kw_only=True)
class UvcConfig:
    """A UVC camera and how to drive it.

    Attributes:
        device: the camera index (``0`` = the first camera) or its device path (``/dev/video0``,
            ``/dev/v4l/by-id/...``); a string of digits is taken as an index.
        intrinsics_path: the intrinsics file (``fx fy cx cy`` on line 1, optional ``width height`` on
            line 2; required: a frame size that differs from line 2 is an error). Read at ``open``.
        width_px: frame width to ask for (None = the driver's default).
        height_px: frame height to ask for (None = the driver's default).
        fps: frame rate to ask for, frames per second (the nominal rate if the driver reports none).
        mjpg: ask for the MJPG FOURCC (compressed frames: 30 fps at 640x480 and above over USB 2).
        api: the OpenCV backend, one of :data:`UVC_APIS`.
        open_timeout_s: how long ``open`` waits for the first frame.
        max_read_failures: failed grabs in a row after which the device counts as lost.
    """

    device: int | str = 0
    intrinsics_path: str = "intrinsics.txt"
    width_px: int | None = 640
    height_px: int | None = 480
    fps: float = 30.0
    mjpg: bool = True
    api: str = "any"
    open_timeout_s: float = 5.0
    max_read_failures: int = 5

    def __post_init__(self) -> None:
        if isinstance(self.device, str) and self.device.strip().isdigit():
            object.__setattr__(self, "device", int(self.device))
        if isinstance(self.device, bool) or not isinstance(self.device, int | str):
            fail("UvcConfig.device", "a camera index (int >= 0) or a device path", self.device)
        if isinstance(self.device, int):
            check_int("UvcConfig.device", self.device, min_value=0)
        elif not self.device.strip():
            fail("UvcConfig.device", "a camera index (int >= 0) or a device path", self.device)
        if not isinstance(self.intrinsics_path, str) or not self.intrinsics_path:
            fail("UvcConfig.intrinsics_path", "the path of an intrinsics file", self.intrinsics_path)
        for name in ("width_px", "height_px"):
            value = getattr(self, name)
            if value is not None:
                check_int(f"UvcConfig.{name}", value, min_value=1, max_value=16384)
        check_range("UvcConfig.fps", self.fps, 0.0, 1000.0, lo_open=True, unit="fps")
        check_bool("UvcConfig.mjpg", self.mjpg)
        check_one_of("UvcConfig.api", self.api, tuple(UVC_APIS))
        check_range("UvcConfig.open_timeout_s", self.open_timeout_s, 0.0, 120.0, lo_open=True, unit="s")
        check_int("UvcConfig.max_read_failures", self.max_read_failures, min_value=1)


class _Grabber:
    """The capture thread's step: grab, time, retrieve; counts failures; owns the capture."""

    def __init__(self, cap: Any, clock: Callable[[], float], stop: threading.Event, name: str, max_failures: int):
        self.cap = cap
        self.clock = clock
        self.stop = stop
        self.name = name
        self.max_failures = max_failures
        self.failures = 0
        self.index = 0
        self.shape: tuple[int, ...] | None = None

    def __call__(self) -> Captured | None:
        ok = bool(self.cap.grab())
        t_s = self.clock()
        image = None
        if ok:
            ok, image = self.cap.retrieve()
        if not ok or image is None:
            if not self.cap.isOpened():
                raise DeviceNotConnectedError(f"{self.name}: the device is gone (isOpened() is False)")
            self.failures += 1
            if self.failures >= self.max_failures:
                raise DeviceNotConnectedError(f"{self.name}: {self.failures} frame grabs in a row failed")
            self.stop.wait(0.01)  # a failing device returns at once: do not spin
            return None
        self.failures = 0
        image = np.asarray(image)
        if image.ndim != 3 or image.shape[2] != 3 or image.dtype != np.uint8:
            raise InputError(f"{self.name}: expected (H, W, 3) uint8 BGR frames, got {image.shape} {image.dtype}")
        if self.shape is None:
            self.shape = image.shape
        elif image.shape != self.shape:
            h0, w0 = self.shape[:2]
            raise CalibrationError(
                f"{self.name}: the frame size changed from {w0}x{h0} to {image.shape[1]}x{image.shape[0]}"
            )
        item = Captured(image, t_s, self.index)
        self.index += 1
        return item

    def release(self) -> None:
        self.cap.release()


class UvcCamera(ThreadedCamera):
    """A UVC camera as a :class:`~byogg.hw.sources.CameraSource` (see the module docstring).

    Example:
        >>> cam = UvcCamera(UvcConfig(device="/dev/video0", intrinsics_path="palm.txt"))
        >>> cam.is_open  # nothing is opened before open()
        False
    """

    def __init__(self, config: UvcConfig) -> None:
        super().__init__(f"uvc camera {config.device!r}", config.fps, config.open_timeout_s)
        self.config = config
        self._calib: IntrinsicsFile | None = None

    def _start(self, clock: Callable[[], float], stop: threading.Event) -> tuple[Step, Callable[[], Any]]:
        cfg = self.config
        self._calib = read_intrinsics_file(cfg.intrinsics_path)
        cap = cv2.VideoCapture(cfg.device, getattr(cv2, UVC_APIS[cfg.api]))
        if not cap.isOpened():
            cap.release()
            raise DeviceNotConnectedError(f"{self._name}: cannot open the camera (isOpened() is False)")
        self._configure(cap)
        grabber = _Grabber(cap, clock, stop, self._name, cfg.max_read_failures)
        return grabber, grabber.release

    def _configure(self, cap: Any) -> None:
        """Ask for the FOURCC, size and rate (FOURCC first: V4L2 drivers list sizes per format)."""
        cfg = self.config
        if cfg.mjpg:
            cap.set(cv2.CAP_PROP_FOURCC, cv2.VideoWriter_fourcc(*"MJPG"))
        if cfg.width_px is not None:
            cap.set(cv2.CAP_PROP_FRAME_WIDTH, cfg.width_px)
        if cfg.height_px is not None:
            cap.set(cv2.CAP_PROP_FRAME_HEIGHT, cfg.height_px)
        cap.set(cv2.CAP_PROP_FPS, cfg.fps)
        fps = float(cap.get(cv2.CAP_PROP_FPS))
        self._fps = fps if np.isfinite(fps) and fps > 0 else cfg.fps
        fourcc = _fourcc_text(cap.get(cv2.CAP_PROP_FOURCC))
        w, h = int(cap.get(cv2.CAP_PROP_FRAME_WIDTH)), int(cap.get(cv2.CAP_PROP_FRAME_HEIGHT))
        logger.info("%s: %dx%d at %.3g fps, FOURCC %s", self._name, w, h, self._fps, fourcc)
        if cfg.mjpg and fourcc not in ("MJPG", "?"):
            logger.warning("%s: asked for MJPG, the driver gives %s", self._name, fourcc)
        if abs(self._fps - cfg.fps) > 0.5:
            logger.warning("%s: asked for %.3g fps, the driver gives %.3g fps", self._name, cfg.fps, self._fps)

    def _intrinsics_for(self, first: Captured) -> Intrinsics:
        assert self._calib is not None  # set by _start
        h, w = first.image.shape[:2]
        return self._calib.for_frames((w, h), self._name)

    def _to_frame(self, item: Captured, intrinsics: Intrinsics) -> RgbFrame:
        rgb = cv2.cvtColor(item.image, cv2.COLOR_BGR2RGB)
        return RgbFrame(image_rgb_u8=rgb, intrinsics=intrinsics, timestamp_s=item.timestamp_s, index=item.index)


@CAMERA.register("uvc", config=UvcConfig, summary="a USB camera through OpenCV (index or device path; intrinsics file)")
def _make_uvc(cfg: UvcConfig) -> UvcCamera:
    """A UVC camera; the device is opened by ``open()``, not here."""
    return UvcCamera(cfg)
