"""``realsense``: an Intel RealSense camera (pyrealsense2, the ``hw`` extra): colour, optional depth.

:meth:`RealsenseCamera.open` starts an ``rs.pipeline`` with a colour stream (``rgb8``) and, when
``depth``, a depth stream (``z16``) aligned to colour (``rs.align(rs.stream.color)``: the depth image
is resampled onto the colour camera's pixels, so both share the colour intrinsics). The intrinsics
come from the device: the colour stream profile's ``fx, fy, ppx, ppy, width, height`` (the lens
distortion the SDK reports is not applied; the D400 colour cameras are rectified). Depth values are
``z16`` counts times the depth sensor's depth scale, as float32 metres (0 = no value).

A capture thread calls ``try_wait_for_frames`` and keeps the newest frameset only (the others are
counted in :attr:`~RealsenseCamera.dropped`). Each frame's ``timestamp_s`` is its capture time on the session
clock: the colour frame's ``get_timestamp()`` (milliseconds) when ``get_frame_timestamp_domain()`` is
``global_time`` (the device's clock converted by the SDK to the host's system clock), mapped onto the session
clock by an offset estimated at the first frames (:class:`~byogg.hw.cameras._device_time.SystemTimeMap`:
robust to a preempted read; a capture time not between ``max_age_s`` before its arrival and its arrival falls
back to the arrival). In the other domains (``hardware_clock``: the device's own clock; ``system_time``: the
host's time at the driver) and with ``timestamps = "arrival"`` it is the session clock when the frameset
arrived in the thread. :attr:`RealsenseCamera.timestamp_domain` and ``timestamps_from`` say which. No frameset within
the read timeout is None (the live loop's watchdog decides what a stall is); an SDK error is
:class:`~byogg.errors.DeviceNotConnectedError` on the next read.
"""

from __future__ import annotations

import logging
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from byogg.errors import CalibrationError, DeviceNotConnectedError, require_package
from byogg.geometry.camera import Intrinsics
from byogg.hw.cameras._device_time import SystemTimeMap
from byogg.hw.cameras._latest import Captured, Step, ThreadedCamera
from byogg.hw.sources import CAMERA
from byogg.types import RgbFrame
from byogg.validate import check_bool, check_int, check_one_of, check_range, fail

__all__ = ["RealsenseCamera", "RealsenseConfig"]

logger = logging.getLogger(__name__)

_POLL_MS = 100  # the thread's wait per call: close() joins within about this


@dataclass(frozen=True, slots=True, kw_only=True)
class RealsenseConfig:
    """Which RealSense camera and which streams.

    Attributes:
        serial: the device's serial number ("" = the first one found).
        width_px: colour width (the frames' width).
        height_px: colour height.
        fps: frame rate of both streams, frames per second (a rate the device offers: 6, 15, 30, 60, 90).
        depth: also stream depth, aligned to colour (``RgbFrame.depth_sensor_m``).
        depth_width_px: depth stream width (before alignment to colour).
        depth_height_px: depth stream height.
        open_timeout_s: how long ``open`` waits for the first frameset.
        timestamps: ``"device"``: a frame's time is the device's capture time when the device gives it on the
            host's clock (the ``global_time`` domain), else its arrival; ``"arrival"``: always its arrival in
            the capture thread.
    """

    serial: str = ""
    width_px: int = 640
    height_px: int = 480
    fps: int = 30
    depth: bool = True
    depth_width_px: int = 640
    depth_height_px: int = 480
    open_timeout_s: float = 5.0
    timestamps: str = "device"

    def __post_init__(self) -> None:
        if not isinstance(self.serial, str) or any(c.isspace() for c in self.serial):
            fail("RealsenseConfig.serial", "a serial number without spaces ('' = the first device)", self.serial)
        for name in ("width_px", "height_px", "depth_width_px", "depth_height_px"):
            check_int(f"RealsenseConfig.{name}", getattr(self, name), min_value=1, max_value=4096)
        check_int("RealsenseConfig.fps", self.fps, min_value=1, max_value=300)
        check_bool("RealsenseConfig.depth", self.depth)
        check_range("RealsenseConfig.open_timeout_s", self.open_timeout_s, 0.0, 120.0, lo_open=True, unit="s")
        check_one_of("RealsenseConfig.timestamps", self.timestamps, ("device", "arrival"))


class _FramesetReader:
    """The capture thread's step: wait for a frameset, align it, copy colour (and depth in metres)."""

    def __init__(self, rs: Any, pipe: Any, align: Any, depth_scale_m: float, clock: Callable[[], float], name: str,
                 time_map: SystemTimeMap | None):
        self.rs = rs
        self.pipe = pipe
        self.align = align
        self.depth_scale_m = depth_scale_m
        self.clock = clock
        self.name = name
        self.time_map = time_map
        self.index = 0
        self.domain = ""  # the timestamp domain of the latest colour frame
        self.timestamps_from = ""  # "device" or "arrival": where the latest frame's time came from

    def _capture_time(self, color: Any, arrival_s: float) -> float:
        domain = color.get_frame_timestamp_domain()
        self.domain = getattr(domain, "name", str(domain))
        if self.time_map is not None and domain == self.rs.timestamp_domain.global_time:
            self.timestamps_from = "device"
            return self.time_map.map(float(color.get_timestamp()) / 1000.0, arrival_s)
        self.timestamps_from = "arrival"
        return arrival_s

    def __call__(self) -> Captured | None:
        try:
            ok, frames = self.pipe.try_wait_for_frames(_POLL_MS)
        except RuntimeError as exc:  # the SDK's error type
            raise DeviceNotConnectedError(f"{self.name}: the device failed ({exc})") from None
        if not ok:
            return None
        t_s = self.clock()
        if self.align is not None:
            frames = self.align.process(frames)
        color = frames.get_color_frame()
        if not color:
            return None
        t_s = self._capture_time(color, t_s)
        image = np.array(np.asanyarray(color.get_data()), dtype=np.uint8, copy=True)  # the SDK reuses its buffer
        depth_m = None
        if self.align is not None:
            depth = frames.get_depth_frame()
            if not depth:
                return None  # an incomplete frameset: every frame of a depth camera has depth
            z16 = np.asanyarray(depth.get_data())
            depth_m = z16.astype(np.float32) * np.float32(self.depth_scale_m)
        item = Captured(image, t_s, self.index, depth_m)
        self.index += 1
        return item

    def release(self) -> None:
        try:
            self.pipe.stop()
        except RuntimeError as exc:  # a lost device may refuse; nothing is left to release
            logger.warning("%s: pipeline stop failed: %s", self.name, exc)


class RealsenseCamera(ThreadedCamera):
    """A RealSense camera as a :class:`~byogg.hw.sources.CameraSource` (see the module docstring).

    Args:
        config: the device and streams.
        rs: the ``pyrealsense2`` module.
        system_clock: the host's OS system clock that the SDK's global time is on (``time.time``).
    """

    def __init__(self, config: RealsenseConfig, rs: Any, system_clock: Callable[[], float] = time.time) -> None:
        super().__init__(f"realsense camera {config.serial or '(first found)'}", config.fps, config.open_timeout_s)
        self.config = config
        self._rs = rs
        self._device_intrinsics: Intrinsics | None = None
        self.depth_scale_m: float | None = None
        """Metres per depth count of the device (known once open with depth)."""
        self._system_clock = system_clock
        self._reader: _FramesetReader | None = None

    def _start(self, clock: Callable[[], float], stop: threading.Event) -> tuple[Step, Callable[[], Any]]:
        rs, cfg = self._rs, self.config
        rs_config = rs.config()
        if cfg.serial:
            rs_config.enable_device(cfg.serial)
        rs_config.enable_stream(rs.stream.color, cfg.width_px, cfg.height_px, rs.format.rgb8, cfg.fps)
        if cfg.depth:
            rs_config.enable_stream(rs.stream.depth, cfg.depth_width_px, cfg.depth_height_px, rs.format.z16, cfg.fps)
        pipe = rs.pipeline()
        try:
            profile = pipe.start(rs_config)
        except RuntimeError as exc:
            raise DeviceNotConnectedError(f"{self._name}: cannot start the pipeline ({exc})") from None
        try:
            k = profile.get_stream(rs.stream.color).as_video_stream_profile().get_intrinsics()
            self._device_intrinsics = Intrinsics(
                fx=float(k.fx), fy=float(k.fy), cx=float(k.ppx), cy=float(k.ppy),
                width_px=int(k.width), height_px=int(k.height),
            )
            scale = float(profile.get_device().first_depth_sensor().get_depth_scale()) if cfg.depth else 0.0
        except (RuntimeError, CalibrationError) as exc:
            pipe.stop()
            raise DeviceNotConnectedError(f"{self._name}: cannot read the intrinsics or depth scale ({exc})") from None
        if cfg.depth and not (np.isfinite(scale) and scale > 0):
            pipe.stop()
            raise DeviceNotConnectedError(f"{self._name}: the depth sensor gives a depth scale of {scale}")
        self.depth_scale_m = scale if cfg.depth else None
        align = rs.align(rs.stream.color) if cfg.depth else None
        time_map = SystemTimeMap(clock, system_clock=self._system_clock) if cfg.timestamps == "device" else None
        self._reader = reader = _FramesetReader(rs, pipe, align, scale, clock, self._name, time_map)
        return reader, reader.release

    @property
    def timestamp_domain(self) -> str:
        """The SDK's timestamp domain of the latest frame (``global_time``, ``hardware_clock``, ``system_time``)."""
        return self._reader.domain if self._reader is not None else ""

    @property
    def timestamps_from(self) -> str:
        """Where the latest frame's time came from: ``"device"`` (its capture time) or ``"arrival"``."""
        return self._reader.timestamps_from if self._reader is not None else ""

    @property
    def timestamp_fallbacks(self) -> int:
        """Frames in the global time domain whose capture time was not believable (they got their arrival)."""
        r = self._reader
        return r.time_map.fallbacks if r is not None and r.time_map is not None else 0

    def _intrinsics_for(self, first: Captured) -> Intrinsics:
        K = self._device_intrinsics
        assert K is not None  # set by _start
        h, w = first.image.shape[:2]
        if first.image.shape != (K.height_px, K.width_px, 3):
            raise CalibrationError(
                f"{self._name}: the colour profile's intrinsics are for {K.width_px}x{K.height_px} images "
                f"but the colour frames are {w}x{h}"
            )
        if first.depth_m is not None and first.depth_m.shape != (h, w):
            dh, dw = first.depth_m.shape
            raise CalibrationError(f"{self._name}: aligned depth is {dw}x{dh}, the colour frames {w}x{h}")
        return K

    def _to_frame(self, item: Captured, intrinsics: Intrinsics) -> RgbFrame:
        return RgbFrame(
            image_rgb_u8=item.image, intrinsics=intrinsics, timestamp_s=item.timestamp_s, index=item.index,
            depth_sensor_m=item.depth_m,
        )


@CAMERA.register(
    "realsense",
    config=RealsenseConfig,
    extra="hw",
    requires=("pyrealsense2",),
    summary="an Intel RealSense camera (colour, depth aligned to colour, intrinsics from the device)",
)
def _make_realsense(cfg: RealsenseConfig) -> RealsenseCamera:
    """A RealSense camera; the pipeline starts in ``open()``, not here."""
    rs = require_package("pyrealsense2", "hw")
    return RealsenseCamera(cfg, rs)
