"""``video``: a video file played as a camera (OpenCV decoding), with an intrinsics file.

Two modes:

- ``realtime=True`` (default): the file plays at its own rate from :meth:`VideoCamera.open` on, as
  a camera would. Frame ``k`` is released at ``t_open + k / fps`` on the session clock (that is its
  ``timestamp_s``) by a decoding thread; only the newest released frame is kept, so a reader slower
  than the file drops frames (counted in :attr:`~VideoCamera.dropped`).
- ``realtime=False``: every frame, in order, as fast as :meth:`~VideoCamera.read` is called
  (decoded in the caller's thread; ``timestamp_s`` is the session clock when it was decoded);
  nothing is dropped.

At the end of the file :meth:`~VideoCamera.read` returns None at once and
:attr:`~VideoCamera.exhausted` is True (a live loop checks it to end the session instead of
treating the silence as a camera stall). ``index`` is the frame's position in the file.
"""

from __future__ import annotations

import threading
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from byogg.errors import CalibrationError, DeviceNotConnectedError, InputError
from byogg.geometry.camera import Intrinsics
from byogg.hw.cameras._intrinsics import IntrinsicsFile, read_intrinsics_file
from byogg.hw.cameras._latest import Captured, EndOfStream, Step, ThreadedCamera, wait_until
from byogg.hw.sources import CAMERA
from byogg.types import RgbFrame
from byogg.validate import check_bool, check_range, fail

__all__ = ["VideoCamera", "VideoConfig"]


@dataclass(frozen=True, slots=True, kw_only=True)
class VideoConfig:
    """A video file and how to play it.

    Attributes:
        path: the video file (any format OpenCV's FFmpeg backend reads: ``.mp4``, ``.avi``, ...).
        intrinsics_path: its intrinsics file (``fx fy cx cy``, optional ``width height``); None =
            ``intrinsics.txt`` beside the video.
        realtime: play at the file's rate from ``open`` on (dropping frames a slow reader misses), or
            give every frame as fast as asked.
        fps: the frame rate, frames per second (None = the one the file gives; required when it gives none).
    """

    path: str = "video.mp4"
    intrinsics_path: str | None = None
    realtime: bool = True
    fps: float | None = None

    def __post_init__(self) -> None:
        if not isinstance(self.path, str) or not self.path:
            fail("VideoConfig.path", "the path of a video file", self.path)
        if self.intrinsics_path is not None and (not isinstance(self.intrinsics_path, str) or not self.intrinsics_path):
            fail("VideoConfig.intrinsics_path", "the path of an intrinsics file (or None)", self.intrinsics_path)
        check_bool("VideoConfig.realtime", self.realtime)
        if self.fps is not None:
            check_range("VideoConfig.fps", self.fps, 0.0, 1000.0, lo_open=True, unit="fps")

    @property
    def intrinsics_file(self) -> Path:
        """The intrinsics file to read."""
        return Path(self.intrinsics_path) if self.intrinsics_path is not None else Path(self.path).parent / "intrinsics.txt"


def _bgr(image: Any, name: str) -> np.ndarray:
    image = np.asarray(image)
    if image.ndim != 3 or image.shape[2] != 3 or image.dtype != np.uint8:
        raise InputError(f"{name}: expected (H, W, 3) uint8 frames, got {image.shape} {image.dtype}")
    return image


class VideoCamera(ThreadedCamera):
    """A video file as a :class:`~byogg.hw.sources.CameraSource` (see the module docstring)."""

    def __init__(self, config: VideoConfig) -> None:
        super().__init__(f"video {config.path}", config.fps or 30.0, open_timeout_s=10.0)
        self.config = config
        self._calib: IntrinsicsFile | None = None
        # realtime=False: the capture, the session clock, the next index, the first frame (read at open)
        self._cap: Any = None
        self._clock: Callable[[], float] | None = None
        self._next_index = 0
        self._pending: Captured | None = None
        self._ended = False

    @property
    def exhausted(self) -> bool:
        """True once the file has ended and its last frame was read (or dropped); False before ``open``."""
        if self.config.realtime:
            return self._slot.exhausted if self._slot is not None else self._ended
        return self._ended

    # -- opening the file (both modes) ------------------------------------------------------------------

    def _open_file(self) -> Any:
        path = Path(self.config.path)
        self._calib = read_intrinsics_file(self.config.intrinsics_file)
        if not path.is_file():
            raise InputError(f"{path}: video file not found")
        cap = cv2.VideoCapture(str(path))
        if not cap.isOpened():
            cap.release()
            raise InputError(f"{path}: OpenCV cannot open this video")
        fps = self.config.fps or float(cap.get(cv2.CAP_PROP_FPS))
        if not (np.isfinite(fps) and fps > 0):
            cap.release()
            raise InputError(f"{path}: the file gives no frame rate; set fps in the video camera's config")
        self._fps = float(fps)
        self._ended = False
        return cap

    def _decode(self, cap: Any) -> np.ndarray | None:
        ok, image = cap.read()
        return _bgr(image, self._name) if ok and image is not None else None

    def _intrinsics_for(self, first: Captured) -> Intrinsics:
        assert self._calib is not None  # set by _open_file
        h, w = first.image.shape[:2]
        return self._calib.for_frames((w, h), self._name)

    def _to_frame(self, item: Captured, intrinsics: Intrinsics) -> RgbFrame:
        if item.image.shape[:2] != (intrinsics.height_px, intrinsics.width_px):
            h, w = item.image.shape[:2]
            raise CalibrationError(f"{self._name}: frame {item.index} is {w}x{h}, the first frames were "
                                   f"{intrinsics.width_px}x{intrinsics.height_px}")
        rgb = cv2.cvtColor(item.image, cv2.COLOR_BGR2RGB)
        return RgbFrame(image_rgb_u8=rgb, intrinsics=intrinsics, timestamp_s=item.timestamp_s, index=item.index)

    # -- realtime=True: the decoding thread of ThreadedCamera ---------------------------------------------

    def _start(self, clock: Callable[[], float], stop: threading.Event) -> tuple[Step, Callable[[], Any]]:
        cap = self._open_file()
        t_open, period_s = clock(), 1.0 / self._fps
        index = 0

        def step() -> Captured | None:
            nonlocal index
            image = self._decode(cap)
            if image is None:
                raise EndOfStream
            t_s = t_open + index * period_s
            if not wait_until(clock, t_s, stop):
                return None  # stopped while waiting
            item = Captured(image, t_s, index)
            index += 1
            return item

        return step, cap.release

    # -- the CameraSource methods, switching on the mode ----------------------------------------------

    def open(self, clock: Callable[[], float]) -> None:
        """Open the file and start playing (realtime) or decode the first frame.

        Raises:
            CalibrationError: the intrinsics file is missing, malformed or for another frame size.
            InputError: the file is missing, unreadable or has no frames.
        """
        if self.config.realtime:
            try:
                super().open(clock)
            except DeviceNotConnectedError:  # the base class's "no first frame"
                what = "the video has no frames" if self._ended else f"no frame within {self._open_timeout_s:g} s"
                raise InputError(f"{self.config.path}: {what}") from None
            return
        if self._cap is not None:
            return
        cap = self._open_file()
        try:
            image = self._decode(cap)
            if image is None:
                raise InputError(f"{self.config.path}: the video has no frames")
            first = Captured(image, clock(), 0)
            self._intrinsics = self._intrinsics_for(first)
        except BaseException:
            cap.release()
            raise
        self._cap, self._clock, self._pending, self._next_index = cap, clock, first, 1

    def read(self, timeout_s: float) -> RgbFrame | None:
        """The newest frame (realtime) or the next one; None at the end of the file (then ``exhausted``).

        Raises:
            DeviceNotConnectedError: not open.
            InputError: a frame the source cannot use.
        """
        if self.config.realtime:
            return super().read(timeout_s)
        if self._cap is None or self._clock is None or self._intrinsics is None:
            if self._ended:
                return None
            raise DeviceNotConnectedError(f"{self._name}: read() before open() or after close()")
        item, self._pending = self._pending, None
        if item is None:
            image = self._decode(self._cap)
            if image is None:
                self._ended = True
                self.close()
                return None
            item = Captured(image, self._clock(), self._next_index)
            self._next_index += 1
        return self._to_frame(item, self._intrinsics)

    def close(self) -> None:
        """Stop playing and release the file (idempotent)."""
        if self.config.realtime:
            slot = self._slot
            if slot is not None:
                self._ended = slot.exhausted
            super().close()
            return
        cap, self._cap, self._pending = self._cap, None, None
        if cap is not None:
            cap.release()


@CAMERA.register("video", config=VideoConfig, summary="a video file played as a camera (at its rate, or every frame)")
def _make_video(cfg: VideoConfig) -> VideoCamera:
    """A video camera; the file is opened by ``open()``, not here."""
    return VideoCamera(cfg)
