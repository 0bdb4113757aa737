"""Start and stop Tobii Pro Glasses 3 recordings from the trial logger (REST API, standard library only).

The glasses serve a REST API on their own address (``http://<serial or IP>/rest/...``); the
authors' trial logger (``chrono``) uses three calls, and so does this adapter:

- ``POST /rest/recorder!start`` with the JSON body ``[]`` -> ``true`` when a recording started;
- ``GET /rest/recorder.folder`` -> the current recording's folder name (a JSON string; ``null``
  when not recording), read *before* stopping;
- ``POST /rest/recorder!stop`` with ``[]`` -> ``true``.

It adds ``POST /rest/recorder!send-event`` with ``[tag, object]`` (the event is stored in the
recording's ``eventdata.gz`` with the recording's timestamp, so trial start/stop can be found in
the recording's own clock), ``recorder!cancel`` and ``GET /rest/recorder.uuid`` /
``recorder.remaining-time`` (the latter is the reachability check of :meth:`connect`).

No proxy is ever used (the glasses are on the local network). Every failure raises
:class:`GlassesError` naming the call, what was expected and what came back.

:func:`recorded_trial` wraps one trial: start, ``trial-start`` event, ... , folder,
``trial-stop`` event, stop, and fills a :class:`TrialRecording` (which gives the trial logger's
CSV row). :class:`SimulatedGlasses3` does the same without glasses (logger dry runs, tests).
"""

from __future__ import annotations

import json
import logging
import time
import urllib.error
import urllib.request
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from typing import Any, Protocol, runtime_checkable

from byogg.errors import ByoggError, DeviceNotConnectedError
from byogg.registry import Registry
from byogg.validate import check_int, check_range, fail

__all__ = [
    "GazeRecorder",
    "GAZE_RECORDER",
    "GlassesError",
    "TobiiGlasses3Config",
    "TobiiGlasses3",
    "SimulatedGlasses3Config",
    "SimulatedGlasses3",
    "TrialRecording",
    "recorded_trial",
]

logger = logging.getLogger(__name__)


class GlassesError(ByoggError, ConnectionError):
    """A Glasses 3 API call failed (unreachable, HTTP error, unexpected answer)."""


@runtime_checkable
class GazeRecorder(Protocol):
    """Something that records eye tracking per trial (the Glasses 3, or a simulation)."""

    @property
    def is_connected(self) -> bool: ...

    def connect(self) -> None: ...

    def close(self) -> None: ...

    def __enter__(self) -> GazeRecorder: ...

    def __exit__(self, *exc: object) -> None: ...

    def start_recording(self) -> float:
        """Start a recording; returns the wall-clock time (``time.time()``) once it has started."""
        ...

    def stop_recording(self) -> float:
        """Stop the recording; returns the wall-clock time at which the stop was asked."""
        ...

    def recording_folder(self) -> str | None:
        """Folder of the recording in progress (None when not recording)."""
        ...

    def send_event(self, tag: str, data: Any = None) -> bool:
        """Store an event in the recording in progress."""
        ...


GAZE_RECORDER: Registry[GazeRecorder] = Registry("gaze_recorder")


@dataclass(frozen=True, slots=True, kw_only=True)
class TobiiGlasses3Config:
    """Where the glasses are.

    Attributes:
        host: the glasses' hostname (their serial number, e.g. ``tg03b-080200045321``) or IP
            address (IPv6 in brackets), optionally ``host:port``; no scheme, no path.
        port: TCP port, appended to ``host`` (None = 80, or the one written in ``host``).
        timeout_s: per-request timeout.
    """

    host: str = ""
    port: int | None = None
    timeout_s: float = 5.0

    def __post_init__(self) -> None:
        h = self.host
        if not isinstance(h, str) or not h or "/" in h or " " in h or h.startswith("http"):
            fail("TobiiGlasses3Config.host", "a hostname or IP address (no scheme or path)", h)
        if self.port is not None:
            check_int("TobiiGlasses3Config.port", self.port, min_value=1, max_value=65535)
        check_range("TobiiGlasses3Config.timeout_s", self.timeout_s, 0.0, 120.0, lo_open=True, unit="s")

    @property
    def base_url(self) -> str:
        """``http://host[:port]/rest/``."""
        host = self.host if self.port is None else f"{self.host}:{self.port}"
        return f"http://{host}/rest/"


class TobiiGlasses3:
    """Recorder control of a Tobii Pro Glasses 3 (see the module docstring).

    Example:
        >>> g = TobiiGlasses3(TobiiGlasses3Config(host="tg03b-080200045321"))
        >>> g.is_connected
        False
    """

    def __init__(self, cfg: TobiiGlasses3Config, *, clock: Callable[[], float] = time.time) -> None:
        self.cfg = cfg
        self.clock = clock
        self._connected = False
        self._recording = False
        self._opener = urllib.request.build_opener(urllib.request.ProxyHandler({}))

    # -- plumbing
    def _call(self, method: str, name: str, body: Any = None) -> Any:
        url = self.cfg.base_url + name
        data = None if method == "GET" else json.dumps([] if body is None else body).encode()
        req = urllib.request.Request(url, data=data, method=method, headers={"Content-Type": "application/json"})
        try:
            with self._opener.open(req, timeout=self.cfg.timeout_s) as resp:
                raw = resp.read()
        except urllib.error.HTTPError as exc:
            raise GlassesError(f"Glasses 3 {method} {name}: expected HTTP 200, got {exc.code} {exc.reason}") from None
        except (urllib.error.URLError, TimeoutError, ConnectionError, OSError) as exc:
            reason = getattr(exc, "reason", exc)
            raise GlassesError(f"Glasses 3 {method} {url}: no answer ({reason}); are the glasses on and on this "
                               f"network?") from None
        text = raw.decode("utf-8", errors="replace").strip()
        if not text:
            return None
        try:
            return json.loads(text)
        except ValueError:
            raise GlassesError(f"Glasses 3 {method} {name}: expected JSON, got {text[:80]!r}") from None

    def get(self, name: str) -> Any:
        """``GET /rest/<name>`` (a property, e.g. ``recorder.folder``) -> the decoded JSON."""
        return self._call("GET", name)

    def post(self, name: str, body: Any = None) -> Any:
        """``POST /rest/<name>`` (an action, e.g. ``recorder!start``) with a JSON body (default ``[]``)."""
        return self._call("POST", name, body)

    def _need(self) -> None:
        if not self._connected:
            raise DeviceNotConnectedError(f"Glasses 3 at {self.cfg.host}: not connected; call connect() first")

    # -- lifecycle
    @property
    def is_connected(self) -> bool:
        return self._connected

    @property
    def is_recording(self) -> bool:
        """Whether this adapter started a recording that it has not stopped."""
        return self._recording

    def connect(self) -> None:
        """Check that the glasses answer (``GET recorder.remaining-time``); idempotent.

        Raises:
            GlassesError: the glasses do not answer.
        """
        if self._connected:
            return
        remaining = self.get("recorder.remaining-time")
        self._connected = True
        logger.info("Glasses 3 at %s: connected (recording time left: %s s)", self.cfg.host, remaining)

    def close(self) -> None:
        """Stop a recording this adapter started (so it is saved), then disconnect; idempotent."""
        if self._connected and self._recording:
            try:
                self.stop_recording()
            except GlassesError as exc:  # pragma: no cover - depends on the device
                logger.warning("%s", exc)
        self._connected = False

    def __enter__(self) -> TobiiGlasses3:
        self.connect()
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # -- recorder
    def start_recording(self) -> float:
        """Start a recording (``recorder!start``); returns ``clock()`` once the glasses confirmed.

        Raises:
            GlassesError: the call failed or the glasses answered something else than ``true``
                (no SD card, card full, already recording, ...).
        """
        self._need()
        ok = self.post("recorder!start")
        if ok is not True:
            raise GlassesError(f"Glasses 3 recorder!start: expected true, got {ok!r} (SD card missing or full, "
                               f"or a recording already running?)")
        self._recording = True
        return self.clock()

    def stop_recording(self) -> float:
        """Stop the recording (``recorder!stop``); returns ``clock()`` taken just before the call."""
        self._need()
        t = self.clock()
        ok = self.post("recorder!stop")
        self._recording = False
        if ok is not True:
            raise GlassesError(f"Glasses 3 recorder!stop: expected true, got {ok!r} (was a recording running?)")
        return t

    def cancel_recording(self) -> None:
        """Discard the recording in progress (``recorder!cancel``)."""
        self._need()
        self.post("recorder!cancel")
        self._recording = False

    def recording_folder(self) -> str | None:
        """``recorder.folder``: the folder of the recording in progress (None when not recording)."""
        self._need()
        v = self.get("recorder.folder")
        return None if v in (None, "") else str(v)

    def recording_uuid(self) -> str | None:
        """``recorder.uuid`` of the recording in progress."""
        self._need()
        v = self.get("recorder.uuid")
        return None if v in (None, "") else str(v)

    def send_event(self, tag: str, data: Any = None) -> bool:
        """``recorder!send-event [tag, data]``: store an event in the recording in progress."""
        self._need()
        return self.post("recorder!send-event", [str(tag), data]) is True


@dataclass(frozen=True, slots=True, kw_only=True)
class SimulatedGlasses3Config:
    """A recorder without glasses.

    Attributes:
        folder_prefix: recording folders are ``<prefix><n>``.
    """

    folder_prefix: str = "sim-recording-"


class SimulatedGlasses3:
    """Behaves like :class:`TobiiGlasses3` without a device; records every call in ``calls``."""

    def __init__(self, cfg: SimulatedGlasses3Config | None = None, *, clock: Callable[[], float] = time.time) -> None:
        self.cfg = cfg or SimulatedGlasses3Config()
        self.clock = clock
        self._connected = False
        self._folder: str | None = None
        self._n = 0
        self.calls: list[tuple[str, Any]] = []
        self.events: list[tuple[str, str, Any]] = []  # (folder, tag, data)

    @property
    def is_connected(self) -> bool:
        return self._connected

    def connect(self) -> None:
        self._connected = True
        self.calls.append(("connect", None))

    def close(self) -> None:
        if self._connected and self._folder is not None:
            self.stop_recording()
        self._connected = False
        self.calls.append(("close", None))

    def __enter__(self) -> SimulatedGlasses3:
        self.connect()
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def _need(self) -> None:
        if not self._connected:
            raise DeviceNotConnectedError("simulated Glasses 3: not connected; call connect() first")

    def start_recording(self) -> float:
        self._need()
        if self._folder is not None:
            raise GlassesError("simulated Glasses 3 recorder!start: expected true, got false (already recording)")
        self._n += 1
        self._folder = f"{self.cfg.folder_prefix}{self._n}"
        self.calls.append(("start", self._folder))
        return self.clock()

    def stop_recording(self) -> float:
        self._need()
        t = self.clock()
        if self._folder is None:
            raise GlassesError("simulated Glasses 3 recorder!stop: expected true, got false (not recording)")
        self.calls.append(("stop", self._folder))
        self._folder = None
        return t

    def recording_folder(self) -> str | None:
        self._need()
        return self._folder

    def send_event(self, tag: str, data: Any = None) -> bool:
        self._need()
        if self._folder is None:
            return False
        self.events.append((self._folder, str(tag), data))
        self.calls.append(("event", tag))
        return True


@GAZE_RECORDER.register("tobii_glasses3", config=TobiiGlasses3Config,
                        summary="Tobii Pro Glasses 3 recorder over its REST API (standard library only)")
def _make_glasses(cfg: TobiiGlasses3Config) -> TobiiGlasses3:
    return TobiiGlasses3(cfg)


@GAZE_RECORDER.register("simulated", config=SimulatedGlasses3Config,
                        summary="a gaze recorder without glasses (dry runs, tests)")
def _make_sim(cfg: SimulatedGlasses3Config) -> SimulatedGlasses3:
    return SimulatedGlasses3(cfg)


@dataclass
class TrialRecording:
    """What :func:`recorded_trial` knows about one trial (filled in as the trial runs).

    Attributes:
        subject: subject id.
        method: control method.
        trial: trial number / id.
        object: object name.
        start_wall_s: ``time.time()`` when the recording had started.
        stop_wall_s: ``time.time()`` when the stop was asked.
        folder: the recording's folder on the glasses (read before stopping).
        events_sent: whether the trial-start / trial-stop events were stored.
    """

    subject: str
    method: str
    trial: str
    object: str = ""
    start_wall_s: float | None = None
    stop_wall_s: float | None = None
    folder: str | None = None
    events_sent: list[str] = field(default_factory=list)

    @property
    def total_time_s(self) -> float | None:
        if self.start_wall_s is None or self.stop_wall_s is None:
            return None
        return self.stop_wall_s - self.start_wall_s

    def chrono_row(self, outcome: str) -> dict[str, Any]:
        """The trial logger's CSV row (the authors' columns + ``Method``)."""
        return {"Trial": self.trial, "Subject": self.subject, "Object": self.object, "Outcome": outcome,
                "Total Time": self.total_time_s, "Start": self.start_wall_s, "Stop": self.stop_wall_s,
                "Folder": self.folder or "", "Method": self.method}


@contextmanager
def recorded_trial(recorder: GazeRecorder, *, subject: str, method: str, trial: str | int, obj: str = "",
                   events: bool = True) -> Iterator[TrialRecording]:
    """Record one trial on the glasses: start, ``trial-start`` event, (the trial), folder, ``trial-stop``, stop.

    The recording is stopped even when the trial raises. Event payloads are
    ``{"subject", "method", "trial", "object"}``.

    Example:
        >>> g = SimulatedGlasses3(clock=lambda: 10.0)
        >>> with g, recorded_trial(g, subject="A1", method="ours", trial=3, obj="mug") as rec:
        ...     pass
        >>> rec.folder, rec.total_time_s, rec.events_sent
        ('sim-recording-1', 0.0, ['trial-start', 'trial-stop'])
    """
    rec = TrialRecording(subject=str(subject), method=str(method), trial=str(trial), object=str(obj))
    payload = {"subject": rec.subject, "method": rec.method, "trial": rec.trial, "object": rec.object}
    rec.start_wall_s = recorder.start_recording()
    try:
        if events and recorder.send_event("trial-start", payload):
            rec.events_sent.append("trial-start")
        yield rec
    finally:
        try:
            rec.folder = recorder.recording_folder()
            if events and recorder.send_event("trial-stop", payload):
                rec.events_sent.append("trial-stop")
        finally:
            rec.stop_wall_s = recorder.stop_recording()
