"""The ``sim`` camera, EMG source and hand: the live components of a :class:`~byogg.live.sim.rig.SimRig`.

Two ways to share one world:

* **a rig object**: ``rig = SimRig(cfg)``; ``SimCamera(rig=rig)``, ``SimEmg(rig=rig)``, ``SimHand(rig=rig)``
  (or :func:`sim_components`). The rig lives as long as its components are open.
* **by name** (what the registries give: ``CAMERA.create("sim", **params)`` and so on): each component holds a
  :class:`~byogg.live.sim.config.SimWorldConfig`; the first one to open creates the rig named
  ``config.world`` and the others with that name (and an equal config) join it; the last one to close ends
  it and frees the name. Nothing outlives the components: two names are two independent worlds.
"""

from __future__ import annotations

import math
import threading
import time
from typing import Any

from byogg.errors import ConfigError, DeviceNotConnectedError, InputError, require_package
from byogg.geometry.camera import Intrinsics
from byogg.hw.base import PROSTHESIS, THUMB_PRESHAPES, ProsthesisState
from byogg.hw.simulated import CommandRecord
from byogg.hw.sources import CAMERA, EMG, Clock, EmgSample
from byogg.live.sim.config import SimWorldConfig, live_study
from byogg.live.sim.rig import SimRig
from byogg.live.sim.senses import SimObserver
from byogg.types import HandCommand, RgbFrame

__all__ = ["SimCamera", "SimEmg", "SimHand", "open_worlds", "sim_components"]

_SLOT_TOLERANCE_S = 1e-6  # a frame slot has come when the clock is this close to it (clock arithmetic)
_SHARED_LOCK = threading.Lock()
_SHARED: dict[str, SimRig] = {}


def open_worlds() -> list[str]:
    """The names of the rigs open by name now (empty once every named component closed)."""
    with _SHARED_LOCK:
        return sorted(_SHARED)


def _join(config: SimWorldConfig) -> SimRig:
    """The open rig named ``config.world`` (created for the first component)."""
    with _SHARED_LOCK:
        rig = _SHARED.get(config.world)
        if rig is not None and rig.closed:
            rig = None
        if rig is None:
            rig = _SHARED[config.world] = SimRig(config)
        elif rig.config != config:
            diff = [k for k in SimWorldConfig.__dataclass_fields__ if getattr(rig.config, k) != getattr(config, k)]
            raise ConfigError(f"sim world {config.world!r}: already open with another config (differs in {diff})")
        return rig


def _leave(rig: SimRig) -> None:
    """Free the rig's name once no component holds it (closed, or never opened: an open that failed)."""
    with _SHARED_LOCK:
        if (rig.closed or not rig.in_use) and _SHARED.get(rig.config.world) is rig:
            del _SHARED[rig.config.world]


class _Member:
    """What the three components share: their rig (given, or joined by name on open)."""

    role = ""

    def __init__(self, config: SimWorldConfig | None = None, *, rig: SimRig | None = None) -> None:
        self.config = rig.config if rig is not None else (config or SimWorldConfig())
        self._given = rig
        self._rig: SimRig | None = None

    @property
    def rig(self) -> SimRig | None:
        """The rig while open."""
        return self._rig

    @property
    def observer(self) -> SimObserver | None:
        """The rig's :class:`~byogg.live.events.SessionObserver` (add it to the session; None while closed)."""
        return self._rig.observer if self._rig is not None else None

    @property
    def exhausted(self) -> bool:
        """Every trial of the world is done: the session should end."""
        return self._rig is not None and self._rig.exhausted

    def _join(self, clock: Clock | None) -> SimRig:
        if self._rig is not None:
            return self._rig
        rig = self._given if self._given is not None else _join(self.config)
        try:
            rig.attach(self.role, clock)
        except BaseException:
            if self._given is None:
                _leave(rig)
            raise
        self._rig = rig
        return rig

    def _part(self) -> None:
        rig, self._rig = self._rig, None
        if rig is not None:
            rig.detach(self.role)
            if self._given is None:
                _leave(rig)

    def _open_rig(self, what: str) -> SimRig:
        if self._rig is None:
            raise DeviceNotConnectedError(f"sim {what}: expected an open component, got a closed one (call open())")
        return self._rig


class SimCamera(_Member):
    """The palm camera of a simulated world (:class:`~byogg.hw.sources.CameraSource`).

    Frames are rendered when read (the world at that moment: RGB and the true z-depth as ``depth_sensor_m``),
    at most ``fps`` times a second: a read waits for the next frame slot, and the slots a late reader missed
    are counted in :attr:`dropped` (a gap in ``index``). Call ``open``, ``read`` and ``close`` from one thread
    (it owns the world's GL context).

    Args:
        config: the world (joined by ``config.world`` on open).
        rig: a rig to use instead (``config`` is then the rig's).
    """

    role = "camera"

    def __init__(self, config: SimWorldConfig | None = None, *, rig: SimRig | None = None) -> None:
        super().__init__(config, rig=rig)
        self._intrinsics: Intrinsics | None = rig.intrinsics if rig is not None else None
        self._t_open_s = 0.0
        self._last_index = -1
        self._dropped = 0
        self._clock: Clock | None = None

    @property
    def intrinsics(self) -> Intrinsics:
        """The rendered frames' intrinsics (the study's palm camera scaled to ``size_wh``)."""
        if self._intrinsics is None:
            self._intrinsics = live_study(self.config).trial.camera
        return self._intrinsics

    @property
    def fps(self) -> float:
        return float(self.config.fps)

    @property
    def dropped(self) -> int:
        return self._dropped

    def open(self, clock: Clock) -> None:
        """Join (or create) the world and start its user; the first trial's scene is built here."""
        rig = self._join(clock)
        self._intrinsics = rig.intrinsics
        self._clock = clock
        self._t_open_s = float(clock())
        self._last_index = -1

    def read(self, timeout_s: float) -> RgbFrame | None:
        """The world rendered now, once the next frame slot (``1 / fps`` after the last) has come; None when it
        does not come within ``timeout_s`` (wall clock), when there is no scene to render, and at once when every
        trial is done (:attr:`exhausted`: the end of the session, as at the end of a recording).

        Raises:
            DeviceNotConnectedError: the camera is not open.
        """
        rig = self._open_rig("camera")
        assert self._clock is not None
        if rig.exhausted:
            return None
        due = self._t_open_s + (self._last_index + 1) / self.fps
        deadline = time.monotonic() + max(0.0, float(timeout_s))
        while (now := float(self._clock())) < due - _SLOT_TOLERANCE_S:
            left = deadline - time.monotonic()
            if left <= 0:
                return None
            time.sleep(min(left, due - now))
        index = max(self._last_index + 1, int(math.floor((now - self._t_open_s + _SLOT_TOLERANCE_S) * self.fps)))
        frame = rig.frame(index)
        if frame is None:
            return None
        if self._last_index >= 0:
            self._dropped += index - self._last_index - 1
        self._last_index = index
        return frame

    def close(self) -> None:
        """Leave the world (idempotent); frees its GL resources."""
        self._part()

    def __enter__(self) -> SimCamera:
        self.open(time.monotonic)
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


class SimEmg(_Member):
    """The simulated user's two EMG envelope channels (:class:`~byogg.hw.sources.EmgSource`), at 100 Hz.

    At rest: baseline noise; when the user triggers: the co-contractions of ``byogg sim trials``' users.

    Args:
        config: the world (joined by ``config.world`` on open).
        rig: a rig to use instead.
    """

    role = "emg"

    def open(self, clock: Clock) -> None:
        """Join (or create) the world; samples count from now."""
        self._join(clock)

    def read(self) -> list[EmgSample]:
        """Every sample the user made since the last call (the world advanced to now), in time order; none once
        every trial is done (:attr:`exhausted`).

        Raises:
            DeviceNotConnectedError: the source is not open.
        """
        return self._open_rig("EMG").emg_samples()

    def close(self) -> None:
        """Leave the world (idempotent)."""
        self._part()

    def __enter__(self) -> SimEmg:
        self.open(time.monotonic)
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


class SimHand(_Member):
    """The simulated Hannes of a world (:class:`~byogg.hw.base.Prosthesis`).

    A command acts at once on the world's hand (its servos ramp to the targets at their speeds, clamped into the
    joint limits; the wrist follows the command's model angles, as the hand of ``byogg sim trials`` does). Bad
    input is refused before anything moves (:class:`~byogg.errors.InputError`: a non-finite value, an unknown
    thumb pre-shape); out-of-range command units are clamped into the Hannes limits. Every call is kept in
    :attr:`records` (session clock).

    Args:
        config: the world (joined by ``config.world`` on connect).
        rig: a rig to use instead.
    """

    role = "hand"

    def __init__(self, config: SimWorldConfig | None = None, *, rig: SimRig | None = None) -> None:
        super().__init__(config, rig=rig)
        self._records: list[CommandRecord] = []
        self._state: ProsthesisState | None = None

    @property
    def is_connected(self) -> bool:
        return self._rig is not None

    @property
    def records(self) -> tuple[CommandRecord, ...]:
        """Every call so far, in order (times on the session clock)."""
        return tuple(self._records)

    def connect(self) -> None:
        """Join (or create) the world (idempotent)."""
        if self._rig is None:
            rig = self._join(None)
            self._state = self._home()
            self._record("connect", {}, rig.clock() if rig.clock is not None else time.monotonic())

    def close(self) -> None:
        """Send the hand home and leave the world (idempotent)."""
        if self._rig is not None:
            self.go_home()
            self._record("close", {}, self._records[-1].t_s)
            self._part()

    def __enter__(self) -> SimHand:
        self.connect()
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def send(self, cmd: HandCommand, *, fingers: bool = False) -> None:
        """The wrist (and the fingers if ``fingers``) to ``cmd``.

        Raises:
            DeviceNotConnectedError: not connected.
            InputError: a non-finite value in ``cmd`` (nothing moves).
        """
        rig = self._open_rig("hand")
        values = {"wps_cmd": cmd.wps_cmd, "wfe_cmd": cmd.wfe_cmd, "wps_deg": cmd.wps_deg, "wfe_deg": cmd.wfe_deg}
        if fingers:
            values["fingers_cmd"] = cmd.fingers_cmd
        _check_finite("send", values)
        safe = rig.hand_model.clamp_command(
            cmd.wps_cmd, cmd.wfe_cmd, cmd.fingers_cmd, wps_deg=cmd.wps_deg, wfe_deg=cmd.wfe_deg, ik=cmd.ik
        )
        t_s = rig.command("send", cmd=safe, fingers=fingers)
        assert self._state is not None
        self._state = ProsthesisState(
            wps_cmd=safe.wps_cmd, wfe_cmd=safe.wfe_cmd,
            fingers_cmd=safe.fingers_cmd if fingers else self._state.fingers_cmd, thumb=self._state.thumb,
        )
        self._record("send", values, t_s, clamped=_clamped(values, safe))

    def close_fingers(self, fingers_cmd: int, *, thumb: str | None = None) -> None:
        """The thumb pre-shape (if given), then the fingers to ``fingers_cmd``.

        Raises:
            DeviceNotConnectedError: not connected.
            InputError: a non-finite ``fingers_cmd`` or an unknown ``thumb`` (nothing moves).
        """
        rig = self._open_rig("hand")
        _check_finite("close_fingers", {"fingers_cmd": fingers_cmd})
        if thumb is not None and thumb not in THUMB_PRESHAPES:
            raise InputError(f"thumb: expected one of {THUMB_PRESHAPES}, got {thumb!r}")
        assert self._state is not None
        safe = rig.hand_model.clamp_command(self._state.wps_cmd, self._state.wfe_cmd, float(fingers_cmd))
        t_s = rig.command("close_fingers", fingers_cmd=safe.fingers_cmd, thumb=thumb)
        self._state = ProsthesisState(
            wps_cmd=self._state.wps_cmd, wfe_cmd=self._state.wfe_cmd, fingers_cmd=safe.fingers_cmd,
            thumb=thumb or self._state.thumb,
        )
        req = {"fingers_cmd": fingers_cmd, **({"thumb": thumb} if thumb is not None else {})}
        self._record("close_fingers", req, t_s, clamped=safe.fingers_cmd != round(float(fingers_cmd)))

    def go_home(self) -> None:
        """Open the fingers, wrist and thumb home.

        Raises:
            DeviceNotConnectedError: not connected.
        """
        rig = self._open_rig("hand")
        t_s = rig.command("go_home")
        self._state = self._home()
        self._record("go_home", {}, t_s)

    # ---- internals
    def _home(self) -> ProsthesisState:
        assert self._rig is not None
        c = self._rig.hand_model.config
        return ProsthesisState(
            wps_cmd=c.home_wps_cmd, wfe_cmd=c.home_wfe_cmd, fingers_cmd=c.home_fingers_cmd,
            thumb=self._rig.study.trial.hand.home_thumb,
        )

    def _record(self, op: str, requested: dict[str, Any], t_s: float, *, clamped: bool = False) -> None:
        assert self._state is not None
        self._records.append(CommandRecord(t_s=float(t_s), op=op, requested=requested, state=self._state,
                                           clamped=clamped))


def _check_finite(op: str, values: dict[str, Any]) -> None:
    for name, v in values.items():
        try:
            ok = math.isfinite(float(v))
        except (TypeError, ValueError):
            ok = False
        if not ok:
            raise InputError(f"sim hand {op}: {name}: expected a finite command value, got {v!r}")


def _clamped(values: dict[str, Any], safe: HandCommand) -> bool:
    return any(round(float(values[k])) != getattr(safe, k) for k in ("wps_cmd", "wfe_cmd", "fingers_cmd") if k in values)


def sim_components(rig: SimRig) -> tuple[SimCamera, SimEmg, SimHand]:
    """The camera, EMG source and hand of ``rig`` (not open yet)."""
    return SimCamera(rig=rig), SimEmg(rig=rig), SimHand(rig=rig)


_SUMMARY = "the MuJoCo world of `byogg sim trials` with a simulated user, shared by the sim camera, EMG and hand"


@CAMERA.register("sim", config=SimWorldConfig, extra="sim", requires=("mujoco",), summary="palm camera of " + _SUMMARY)
def _make_camera(cfg: SimWorldConfig) -> SimCamera:
    require_package("mujoco", "sim")  # the world opens later; name the extra now
    return SimCamera(cfg)


@EMG.register("sim", config=SimWorldConfig, extra="sim", requires=("mujoco",), summary="EMG of the user in " + _SUMMARY)
def _make_emg(cfg: SimWorldConfig) -> SimEmg:
    require_package("mujoco", "sim")  # the world opens later; name the extra now
    return SimEmg(cfg)


@PROSTHESIS.register(
    "sim", config=SimWorldConfig, extra="sim", requires=("mujoco",), summary="the Hannes hand in " + _SUMMARY
)
def _make_hand(cfg: SimWorldConfig) -> SimHand:
    require_package("mujoco", "sim")  # the world opens later; name the extra now
    return SimHand(cfg)
