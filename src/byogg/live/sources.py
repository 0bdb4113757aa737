"""Recordings played as live sources: a sequence folder as a camera (``folder``), an ``emg.csv`` as EMG (``csv``).

Both play the recording in real time on the session clock (``byogg.hw.sources.Clock``). A recorded time
``r`` (a frame's timestamp, a sample's ``t_s``; seconds) plays at session time ``origin + r``, where
``origin`` is

- ``time_origin = "open"`` (default): the clock's value at :meth:`open`, so the recording's time 0 is the
  moment the source opened;
- ``time_origin = "clock"``: 0, so the recorded times are session times as they are. With a session clock
  that starts at 0 this plays a camera and an EMG source of one recording exactly in step (each opened at
  its own moment would be apart by the time between the two opens).

A frame's time is meta.json's ``timestamps`` (a recorded live session's real capture times) or ``i / fps``
(:meth:`byogg.io.sequence.Sequence.timestamp_s`). The camera gives the newest frame due: the frames that
came due since the last :meth:`FolderCamera.read` but the newest are dropped (counted in ``dropped``), so a
reader slower than the recording never builds a backlog. A frame is read from disk only when it is the one
returned (dropped frames cost nothing; a read takes the decoding time). ``RgbFrame.index`` is the frame's
number in the folder (a gap is a dropped frame); ``depth_sensor_m`` is set when the folder has ``depth/``
(and ``depth`` is on). With ``realtime = False`` the camera gives every frame in order as fast as it is read
(``timestamp_s`` is then the session clock at the read) and drops none.

At the end, :meth:`read` returns None (``[]`` for EMG) at once and ``exhausted`` is True: a live loop checks
it to end the session instead of taking the silence for a stalled camera or a lost EMG stream.

Importing this module registers ``folder`` in :data:`byogg.hw.sources.CAMERA` and ``csv`` in
:data:`byogg.hw.sources.EMG` (they are here, above ``byogg.hw``, because they read the sequence contract of
``byogg.io``).
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from byogg.errors import DeviceNotConnectedError
from byogg.geometry.camera import Intrinsics
from byogg.hw.sources import CAMERA, EMG, Clock, EmgSample
from byogg.io.sequence import Sequence, open_sequence, read_emg_csv
from byogg.types import RgbFrame
from byogg.validate import check_bool, check_one_of, fail

__all__ = ["CsvEmg", "CsvEmgConfig", "FolderCamera", "FolderCameraConfig"]

_ORIGINS = ("open", "clock")
_POLL_S = 0.005  # the longest sleep between two looks at the session clock (it may run faster than real time)


def _check_path(what: str, path: object) -> None:
    if not isinstance(path, str) or not path:
        fail(what, "a path", path)


@dataclass(frozen=True, slots=True, kw_only=True)
class FolderCameraConfig:
    """A sequence folder played as a camera.

    Attributes:
        path: the sequence folder (``rgb/``, ``intrinsics.txt``, optional ``depth/`` and ``meta.json``).
        depth: give each frame the folder's depth (``depth_sensor_m``) when it has ``depth/``.
        realtime: play at the recorded times (dropping the frames a slow reader misses), or give every frame
            in order as fast as asked.
        time_origin: where the recording's time 0 plays on the session clock: ``"open"`` (the moment of
            :meth:`FolderCamera.open`) or ``"clock"`` (session time 0).
    """

    path: str = "sequence"
    depth: bool = True
    realtime: bool = True
    time_origin: str = "open"

    def __post_init__(self) -> None:
        _check_path("FolderCameraConfig.path", self.path)
        check_bool("FolderCameraConfig.depth", self.depth)
        check_bool("FolderCameraConfig.realtime", self.realtime)
        check_one_of("FolderCameraConfig.time_origin", self.time_origin, _ORIGINS)


class FolderCamera:
    """A sequence folder as a :class:`~byogg.hw.sources.CameraSource` (see the module docstring)."""

    def __init__(self, config: FolderCameraConfig) -> None:
        self.config = config
        self._seq: Sequence | None = None
        self._clock: Clock | None = None
        self._times_s: NDArray[np.float64] = np.zeros(0)
        self._next = 0
        self._dropped = 0
        self._fps = 30.0

    def __repr__(self) -> str:
        return f"<FolderCamera {self.config.path} {'open' if self._seq is not None else 'closed'}>"

    @property
    def intrinsics(self) -> Intrinsics:
        """The frames' intrinsics (the folder's ``intrinsics.txt``); None before :meth:`open`."""
        return self._seq.intrinsics if self._seq is not None else None  # type: ignore[return-value]

    @property
    def fps(self) -> float:
        """The folder's nominal rate (meta.json ``fps``, default 30) once open."""
        return self._fps

    @property
    def dropped(self) -> int:
        """Frames that came due but were replaced by a newer one before :meth:`read` took them."""
        return self._dropped

    @property
    def exhausted(self) -> bool:
        """True once the last frame was returned; False before :meth:`open`."""
        return self._seq is not None and self._next >= len(self._seq)

    def open(self, clock: Clock) -> None:
        """Open and check the folder; its time 0 plays now (``time_origin = "open"``) or at session time 0.

        Raises:
            SequenceError: the folder does not follow the sequence contract (naming the file).
            CalibrationError: a missing or bad ``intrinsics.txt``.
        """
        if self._seq is not None:
            return
        seq = open_sequence(self.config.path)
        origin = clock() if self.config.time_origin == "open" else 0.0
        self._times_s = origin + np.array([seq.timestamp_s(i) for i in range(len(seq))], dtype=np.float64)
        self._seq, self._clock, self._fps = seq, clock, seq.fps
        self._next, self._dropped = 0, 0

    def _frame(self, i: int, t_s: float) -> RgbFrame:
        assert self._seq is not None
        rgb, depth = self._seq.read(i)
        return RgbFrame(image_rgb_u8=rgb, intrinsics=self._seq.intrinsics, timestamp_s=t_s, index=i,
                        depth_sensor_m=depth if self.config.depth else None)

    def read(self, timeout_s: float) -> RgbFrame | None:
        """The newest frame due (realtime) or the next one, waiting up to ``timeout_s`` for one to come due.

        ``timeout_s`` is session-clock time, and at most as much real time (a clock that runs faster than
        real time ends the wait sooner; one that stands still, after ``timeout_s`` of real time).

        Raises:
            DeviceNotConnectedError: not open.
            InputError: an unreadable or wrong-size frame file (naming it).
        """
        seq, clock = self._seq, self._clock
        if seq is None or clock is None:
            raise DeviceNotConnectedError(f"folder camera {self.config.path}: read() before open() or after close()")
        n = len(seq)
        if self._next >= n:
            return None
        if not self.config.realtime:
            self._next += 1
            return self._frame(self._next - 1, clock())
        t_end_s, real_end_s = clock() + timeout_s, time.monotonic() + timeout_s
        while True:
            now_s = clock()
            due = int(np.searchsorted(self._times_s, now_s, side="right")) - 1  # the newest frame due
            if due >= self._next:
                self._dropped += due - self._next
                self._next = due + 1
                return self._frame(due, float(self._times_s[due]))
            real_left_s = real_end_s - time.monotonic()
            if now_s >= t_end_s or real_left_s <= 0:
                return None
            time.sleep(max(0.0, min(float(self._times_s[self._next]) - now_s, t_end_s - now_s, real_left_s, _POLL_S)))

    def close(self) -> None:
        """Forget the folder (idempotent; ``dropped`` keeps its count)."""
        self._seq = self._clock = None

    def __enter__(self) -> FolderCamera:
        self.open(time.monotonic)
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


@dataclass(frozen=True, slots=True, kw_only=True)
class CsvEmgConfig:
    """An ``emg.csv`` (header ``t_s,open,close``) played as an EMG source.

    Attributes:
        path: the file, or a sequence folder holding ``emg.csv``.
        time_origin: where the file's time 0 plays on the session clock: ``"open"`` (the moment of
            :meth:`CsvEmg.open`) or ``"clock"`` (session time 0).
    """

    path: str = "emg.csv"
    time_origin: str = "open"

    def __post_init__(self) -> None:
        _check_path("CsvEmgConfig.path", self.path)
        check_one_of("CsvEmgConfig.time_origin", self.time_origin, _ORIGINS)


class CsvEmg:
    """An ``emg.csv`` as an :class:`~byogg.hw.sources.EmgSource`: each sample comes due at its time."""

    def __init__(self, config: CsvEmgConfig) -> None:
        self.config = config
        self._samples: list[EmgSample] | None = None
        self._clock: Clock | None = None
        self._next = 0

    def __repr__(self) -> str:
        return f"<CsvEmg {self.config.path} {'open' if self._samples is not None else 'closed'}>"

    @property
    def exhausted(self) -> bool:
        """True once every sample was returned; False before :meth:`open`."""
        return self._samples is not None and self._next >= len(self._samples)

    def open(self, clock: Clock) -> None:
        """Read and check the file; its time 0 plays now (``time_origin = "open"``) or at session time 0.

        Raises:
            SequenceError: no such file, a wrong header, bad values or times not increasing (naming the line).
        """
        if self._samples is not None:
            return
        path = Path(self.config.path)
        rows = read_emg_csv(path / "emg.csv" if path.is_dir() else path)
        origin = clock() if self.config.time_origin == "open" else 0.0
        self._samples = [EmgSample(origin + float(t), float(o), float(c)) for t, o, c in rows]
        self._clock, self._next = clock, 0

    def read(self) -> list[EmgSample]:
        """Every sample that came due since the last call, in time order (non-blocking).

        Raises:
            DeviceNotConnectedError: not open.
        """
        samples, clock = self._samples, self._clock
        if samples is None or clock is None:
            raise DeviceNotConnectedError(f"csv EMG {self.config.path}: read() before open() or after close()")
        now_s, start = clock(), self._next
        end = start
        while end < len(samples) and samples[end].t_s <= now_s:
            end += 1
        self._next = end
        return samples[start:end]

    def close(self) -> None:
        """Stop (idempotent); a later :meth:`open` starts the file again."""
        self._samples = self._clock = None

    def __enter__(self) -> CsvEmg:
        self.open(time.monotonic)
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


@CAMERA.register("folder", config=FolderCameraConfig, summary="a sequence folder played as a camera, at its recorded times")
def _make_folder(cfg: FolderCameraConfig) -> FolderCamera:
    """A folder camera; the folder is opened and checked by ``open()``, not here."""
    return FolderCamera(cfg)


@EMG.register("csv", config=CsvEmgConfig, summary="an emg.csv played as EMG, at its recorded times")
def _make_csv(cfg: CsvEmgConfig) -> CsvEmg:
    """A csv EMG source; the file is read and checked by ``open()``, not here."""
    return CsvEmg(cfg)
