"""Live sources: a camera gives frames, an EMG source gives envelope samples (Protocols + registries).

Both run on the *session clock*, one monotonic clock in seconds that the live loop hands to
``open(clock)`` (``time.monotonic`` unless a test or a simulation passes its own). Every frame's
``timestamp_s`` and every sample's ``t_s`` are capture times on that clock: a source that has
its own clock (a camera's, an LSL stream's) maps it onto the session clock.

A camera source keeps only the newest frame: :meth:`CameraSource.read` returns the newest frame
captured since the previous call and counts the older ones it dropped (``dropped``), so a slow
consumer never builds a backlog. An EMG source keeps every sample: :meth:`EmgSource.read`
returns all samples since the previous call, in time order (a trigger detector must see them all).

Expected conditions are values: no new frame within the timeout is ``None``, no new sample is an
empty list. A source that cannot go on (the device is gone, the file is corrupt) raises a
:class:`~byogg.errors.ByoggError` (``DeviceNotConnectedError``, ``InputError``); the live loop
turns it into the safe state. Sources are context managers (``with source: ...`` opens with
``time.monotonic`` and closes).

Implementations register in :data:`CAMERA` and :data:`EMG` (``byogg list camera``, ``byogg list emg``);
third-party ones through the entry points ``byogg.camera`` and ``byogg.emg``.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Protocol, runtime_checkable

from byogg.geometry.camera import Intrinsics
from byogg.registry import Registry
from byogg.types import RgbFrame
from byogg.validate import check_finite

__all__ = ["CAMERA", "EMG", "CameraSource", "Clock", "EmgSample", "EmgSource"]

Clock = Callable[[], float]
"""The session clock: monotonic seconds."""


@runtime_checkable
class CameraSource(Protocol):
    """A camera (or a recording played as one) on the session clock."""

    @property
    def intrinsics(self) -> Intrinsics:
        """The intrinsics of the frames :meth:`read` returns (their size included); known once open."""
        ...

    @property
    def fps(self) -> float:
        """The nominal frame rate in frames per second."""
        ...

    @property
    def dropped(self) -> int:
        """Frames captured but never returned by :meth:`read` (a newer one replaced them)."""
        ...

    def open(self, clock: Clock) -> None:
        """Start capturing; frame times are on ``clock``.

        Raises:
            DeviceNotConnectedError: the device cannot be opened.
            CalibrationError: the intrinsics do not match the frames.
        """
        ...

    def read(self, timeout_s: float) -> RgbFrame | None:
        """The newest frame captured since the last call, waiting up to ``timeout_s``; None if none came.

        The frame's ``timestamp_s`` is its capture time on the session clock, ``index`` the source's own
        frame counter (a gap in it is a dropped frame), ``depth_sensor_m`` set when the camera has depth.

        Raises:
            ByoggError: the source cannot go on (device lost, unreadable file).
        """
        ...

    def close(self) -> None:
        """Stop capturing and release the device (idempotent)."""
        ...

    def __enter__(self) -> CameraSource: ...

    def __exit__(self, *exc: object) -> None: ...


@dataclass(frozen=True, slots=True)
class EmgSample:
    """One EMG envelope sample on the session clock.

    Attributes:
        t_s: capture time in seconds (session clock).
        open: the opening channel's envelope (normalised; 1 = the calibrated level).
        close: the closing channel's envelope (normalised).
    """

    t_s: float
    open: float
    close: float

    def __post_init__(self) -> None:
        check_finite("EMG sample t_s", self.t_s)
        check_finite("EMG sample open", self.open)
        check_finite("EMG sample close", self.close)


@runtime_checkable
class EmgSource(Protocol):
    """Two-channel EMG envelopes (open, close) on the session clock."""

    def open(self, clock: Clock) -> None:
        """Start receiving; sample times are on ``clock``.

        Raises:
            DeviceNotConnectedError: the device or stream cannot be found or opened.
        """
        ...

    def read(self) -> list[EmgSample]:
        """Every sample received since the last call, in time order (non-blocking; may be empty).

        Raises:
            ByoggError: the source cannot go on (device lost, unreadable file).
        """
        ...

    def close(self) -> None:
        """Stop receiving and release the device (idempotent)."""
        ...

    def __enter__(self) -> EmgSource: ...

    def __exit__(self, *exc: object) -> None: ...


CAMERA: Registry[CameraSource] = Registry("camera")
"""Registry of camera sources (``uvc``, ``realsense``, ``video``, ``folder``, ``sim``)."""

EMG: Registry[EmgSource] = Registry("emg")
"""Registry of EMG sources (``lsl``, ``serial``, ``csv``, ``keyboard``, ``sim``)."""
