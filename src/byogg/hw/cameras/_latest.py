"""The newest-frame mailbox and the capture thread shared by the camera sources.

A camera source runs its device in a :class:`CaptureThread`: the thread calls a ``step`` function
as fast as the device delivers and puts each :class:`Captured` frame in a :class:`NewestSlot`,
which holds one frame only. A frame that is replaced before the consumer took it is *dropped* and
counted; so :meth:`NewestSlot.take` always returns the newest frame and a slow consumer never builds
a backlog. An exception in ``step`` ends the thread and is raised by the next ``take`` (in the
consumer's thread); :class:`EndOfStream` from ``step`` ends it cleanly (the end of a file).
"""

from __future__ import annotations

import logging
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from byogg.errors import DeviceNotConnectedError
from byogg.geometry.camera import Intrinsics
from byogg.types import RgbFrame

__all__ = ["Captured", "CaptureThread", "EndOfStream", "NewestSlot", "ThreadedCamera", "wait_until"]

logger = logging.getLogger(__name__)


class EndOfStream(Exception):
    """Raised by a capture ``step`` when the source has no more frames (the end of a file)."""


@dataclass(frozen=True, slots=True)
class Captured:
    """One frame as the device gave it, before conversion to an :class:`~byogg.types.RgbFrame`.

    Attributes:
        image: (H, W, 3) uint8, in the device's channel order (BGR for OpenCV, RGB for RealSense).
        timestamp_s: capture time on the session clock.
        index: the source's frame counter (0 for the first frame captured after ``open``).
        depth_m: (H, W) float32 metres aligned to ``image`` (0 = no value), or None.
    """

    image: NDArray[np.uint8]
    timestamp_s: float
    index: int
    depth_m: NDArray[np.float32] | None = None


class NewestSlot:
    """A one-frame mailbox: ``put`` replaces an unread frame (counted in ``dropped``), ``take`` waits.

    Thread-safe; one producer (the capture thread) and one consumer.
    """

    def __init__(self) -> None:
        self._cond = threading.Condition()
        self._item: Captured | None = None
        self._error: BaseException | None = None
        self._finished = False
        self._dropped = 0
        self._put = 0

    @property
    def dropped(self) -> int:
        """Frames replaced by a newer one before they were taken."""
        with self._cond:
            return self._dropped

    @property
    def captured(self) -> int:
        """Frames put so far."""
        with self._cond:
            return self._put

    @property
    def exhausted(self) -> bool:
        """The producer finished (:meth:`finish`) and the last frame has been taken."""
        with self._cond:
            return self._finished and self._item is None

    def put(self, item: Captured) -> None:
        """Offer the newest frame; an older unread one is dropped."""
        with self._cond:
            if self._item is not None:
                self._dropped += 1
            self._item = item
            self._put += 1
            self._cond.notify_all()

    def fail(self, exc: BaseException) -> None:
        """Make every later :meth:`take` raise ``exc`` (the source cannot go on)."""
        with self._cond:
            self._error = exc
            self._cond.notify_all()

    def finish(self) -> None:
        """No frame will follow; :meth:`take` returns the pending one (if any), then None at once."""
        with self._cond:
            self._finished = True
            self._cond.notify_all()

    def _ready(self) -> bool:
        return self._item is not None or self._error is not None or self._finished

    def take(self, timeout_s: float) -> Captured | None:
        """The newest frame not taken yet, waiting up to ``timeout_s``; None if none came.

        Raises:
            BaseException: the error given to :meth:`fail` (it wins over a pending frame: the
                device is gone, its last frame is stale).
        """
        with self._cond:
            self._cond.wait_for(self._ready, timeout=max(0.0, timeout_s))
            if self._error is not None:
                if self._item is not None:
                    self._dropped += 1
                    self._item = None
                raise self._error
            item, self._item = self._item, None
            return item

    def peek(self, timeout_s: float) -> Captured | None:
        """Like :meth:`take` but leaves the frame in the slot (``open`` checks the first frame)."""
        with self._cond:
            self._cond.wait_for(self._ready, timeout=max(0.0, timeout_s))
            if self._error is not None:
                raise self._error
            return self._item


class CaptureThread:
    """Calls ``step`` in a daemon thread until stopped, putting each frame it returns in ``slot``.

    Args:
        name: the thread's name (for logs).
        step: returns the next :class:`Captured` frame, or None when there was none this time (it
            must return within a bounded time, so that :meth:`stop` can join); raises
            :class:`EndOfStream` when there are no more frames, or any exception when the device
            cannot go on (stored in ``slot``, raised by the consumer's next ``take``).
        slot: where frames go.
        on_exit: called in the thread when it ends (it releases the device in the thread that used it).
        stop: the event :meth:`stop` sets (a ``step`` that waits can wait on it); a new one if None.
    """

    def __init__(
        self,
        name: str,
        step: Callable[[], Captured | None],
        slot: NewestSlot,
        on_exit: Callable[[], Any] | None = None,
        stop: threading.Event | None = None,
    ) -> None:
        self._step = step
        self._slot = slot
        self._on_exit = on_exit
        self._stop = stop if stop is not None else threading.Event()
        self._thread = threading.Thread(target=self._run, name=name, daemon=True)

    def start(self) -> None:
        self._thread.start()

    def is_alive(self) -> bool:
        return self._thread.is_alive()

    def _run(self) -> None:
        try:
            while not self._stop.is_set():
                item = self._step()
                if item is not None:
                    self._slot.put(item)
        except EndOfStream:
            self._slot.finish()
        except Exception as exc:  # raised again in the consumer's thread by NewestSlot.take
            logger.error("%s: capture stopped: %s", self._thread.name, exc)
            self._slot.fail(exc)
        finally:
            if self._on_exit is not None:
                self._on_exit()

    def stop(self, timeout_s: float = 2.0) -> bool:
        """Ask the thread to stop and wait up to ``timeout_s`` for it; True if it ended."""
        self._stop.set()
        if self._thread.is_alive() and self._thread is not threading.current_thread():
            self._thread.join(timeout_s)
        if self._thread.is_alive():
            logger.warning("%s: capture thread still running %.1f s after stop", self._thread.name, timeout_s)
            return False
        return True


def wait_until(clock: Callable[[], float], t_s: float, stop: threading.Event) -> bool:
    """Sleep until ``clock() >= t_s`` or ``stop`` is set; True when the time came (False: stopped)."""
    while True:
        delay = t_s - clock()
        if delay <= 0:
            return True
        if stop.wait(min(delay, 0.05)):
            return False


Step = Callable[[], Captured | None]


class ThreadedCamera:
    """The :class:`~byogg.hw.sources.CameraSource` behaviour around a :class:`CaptureThread`.

    A subclass opens its device in :meth:`_start` (returning the thread's ``step`` and the function
    that releases the device), gives the intrinsics from the first frame in :meth:`_intrinsics_for`
    (checking its size), and converts a :class:`Captured` frame in :meth:`_to_frame`. :meth:`open`
    waits up to ``open_timeout_s`` for the first frame; a frame stays in the slot until :meth:`read`
    takes it. Before :meth:`open` ``intrinsics`` is None (it is known from the first frame).

    Args:
        name: the source, for messages (``"uvc camera 0"``).
        fps: the nominal frame rate until the device reports its own.
        open_timeout_s: how long :meth:`open` waits for the first frame.
    """

    def __init__(self, name: str, fps: float, open_timeout_s: float) -> None:
        self._name = name
        self._fps = float(fps)
        self._open_timeout_s = open_timeout_s
        self._slot: NewestSlot | None = None
        self._thread: CaptureThread | None = None
        self._intrinsics: Intrinsics | None = None
        self._dropped_closed = 0

    def __repr__(self) -> str:
        return f"<{type(self).__name__} {self._name} {'open' if self.is_open else 'closed'}>"

    # -- for subclasses -------------------------------------------------------------------------------

    def _start(self, clock: Callable[[], float], stop: threading.Event) -> tuple[Step, Callable[[], Any]]:
        """Open the device; return ``(step, release)`` (``release`` runs in the capture thread at its end)."""
        raise NotImplementedError

    def _intrinsics_for(self, first: Captured) -> Intrinsics:
        """The intrinsics of the frames, from the first one (raises CalibrationError on a size mismatch)."""
        raise NotImplementedError

    def _to_frame(self, item: Captured, intrinsics: Intrinsics) -> RgbFrame:
        """The RgbFrame of a captured frame (channel order converted to RGB)."""
        raise NotImplementedError

    # -- CameraSource -----------------------------------------------------------------------------------

    @property
    def intrinsics(self) -> Intrinsics:
        """The frames' intrinsics; None before the first :meth:`open` (the size comes from the device)."""
        return self._intrinsics  # type: ignore[return-value]

    @property
    def fps(self) -> float:
        """The nominal frame rate in frames per second (the device's once open, if it reports one)."""
        return self._fps

    @property
    def dropped(self) -> int:
        """Frames captured since :meth:`open` that a newer one replaced before :meth:`read` took them."""
        return self._slot.dropped if self._slot is not None else self._dropped_closed

    @property
    def is_open(self) -> bool:
        return self._slot is not None

    def open(self, clock: Callable[[], float]) -> None:
        """Open the device and start capturing on ``clock`` (no-op when already open).

        Raises:
            DeviceNotConnectedError: the device cannot be opened or gives no frame within ``open_timeout_s``.
            CalibrationError: the intrinsics do not match the frames.
        """
        if self._slot is not None:
            return
        slot = NewestSlot()
        stop = threading.Event()
        step, release = self._start(clock, stop)
        thread = CaptureThread(self._name, step, slot, release, stop)
        self._slot, self._thread, self._dropped_closed = slot, thread, 0
        thread.start()
        try:
            first = slot.peek(self._open_timeout_s)
            if first is None:
                raise DeviceNotConnectedError(
                    f"{self._name}: no frame within {self._open_timeout_s:g} s of opening (open_timeout_s)"
                )
            self._intrinsics = self._intrinsics_for(first)
        except BaseException:
            self.close()
            raise

    def read(self, timeout_s: float) -> RgbFrame | None:
        """The newest frame not read yet, waiting up to ``timeout_s``; None if none came.

        Raises:
            DeviceNotConnectedError: not open, or the device was lost.
            ByoggError: the device delivered frames the source cannot use (e.g. their size changed).
        """
        slot, intrinsics = self._slot, self._intrinsics
        if slot is None or intrinsics is None:
            raise DeviceNotConnectedError(f"{self._name}: read() before open() or after close()")
        item = slot.take(timeout_s)
        return None if item is None else self._to_frame(item, intrinsics)

    def close(self) -> None:
        """Stop the capture thread and release the device (idempotent)."""
        slot, thread = self._slot, self._thread
        self._slot = self._thread = None
        if thread is not None:
            thread.stop()
        if slot is not None:
            self._dropped_closed = slot.dropped
            slot.finish()

    def __enter__(self) -> ThreadedCamera:
        self.open(time.monotonic)
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
