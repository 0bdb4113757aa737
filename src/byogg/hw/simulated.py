"""A simulated hand driver that records every command with a timestamp.

It moves instantly (the last commanded position is the position) and enforces the command
limits, either by clamping (default; logged and flagged on the record) or by refusing the
command (:class:`~byogg.errors.InputError`, nothing moves; the record is flagged). Use it in
tests, in replays and as the reference for real drivers.

Timestamps come from ``clock`` (default :func:`time.monotonic`). When replaying a recording
through the controller, pass the controller's event time, e.g.
``SimulatedProsthesis(clock=lambda: controller.now_s or 0.0)``.

Example:
    >>> hand = SimulatedProsthesis(clock=lambda: 0.0)
    >>> with hand:
    ...     hand.close_fingers(150)  # above the 0..100 range: clamped
    ...     hand.state.fingers_cmd
    100
    >>> [r.op for r in hand.records]
    ['connect', 'close_fingers', 'go_home', 'close']
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

from byogg.errors import DeviceNotConnectedError, InputError
from byogg.hw.base import PROSTHESIS, THUMB_PRESHAPES, ProsthesisState
from byogg.hw.limits import LIMIT_POLICIES, check_thumb, limit_command
from byogg.types import HandCommand
from byogg.validate import check_int, check_one_of, fail

__all__ = ["SimulatedProsthesisConfig", "CommandRecord", "SimulatedProsthesis"]

logger = logging.getLogger(__name__)

_LIMIT_POLICIES = LIMIT_POLICIES


def _check_range(name: str, rng: tuple[int, int]) -> None:
    if len(rng) != 2 or not all(isinstance(v, int) for v in rng) or not rng[0] < rng[1]:
        fail(name, "(low, high) integers with low < high", rng)


@dataclass(frozen=True, slots=True, kw_only=True)
class SimulatedProsthesisConfig:
    """Limits and home pose of the simulated hand (defaults: the authors' Hannes values).

    Attributes:
        wps_cmd_range: accepted WPS commands (authors -100..100).
        wfe_cmd_range: accepted WFE commands (authors 0..100).
        fingers_cmd_range: accepted finger commands (0 open; the authors' width mapping sends up to 95).
        home_wps_cmd: WPS at home (authors 0).
        home_wfe_cmd: WFE at home (authors 50).
        home_fingers_cmd: fingers at home (0 = open).
        home_thumb: thumb pre-shape at home (authors ``lateral``).
        thumb_preshapes: accepted thumb pre-shapes.
        limit_policy: ``"clamp"`` (move to the nearest limit) or ``"refuse"`` (raise, do not move).
        home_on_close: send the hand home before disconnecting (as the authors' SIGINT handler).
    """

    wps_cmd_range: tuple[int, int] = (-100, 100)
    wfe_cmd_range: tuple[int, int] = (0, 100)
    fingers_cmd_range: tuple[int, int] = (0, 100)
    home_wps_cmd: int = 0
    home_wfe_cmd: int = 50
    home_fingers_cmd: int = 0
    home_thumb: str = "lateral"
    thumb_preshapes: tuple[str, ...] = THUMB_PRESHAPES
    limit_policy: str = "clamp"
    home_on_close: bool = True

    def __post_init__(self) -> None:
        _check_range("wps_cmd_range", self.wps_cmd_range)
        _check_range("wfe_cmd_range", self.wfe_cmd_range)
        _check_range("fingers_cmd_range", self.fingers_cmd_range)
        for name, rng in (
            ("home_wps_cmd", self.wps_cmd_range),
            ("home_wfe_cmd", self.wfe_cmd_range),
            ("home_fingers_cmd", self.fingers_cmd_range),
        ):
            check_int(name, getattr(self, name), min_value=rng[0], max_value=rng[1])
        check_one_of("home_thumb", self.home_thumb, self.thumb_preshapes)
        check_one_of("limit_policy", self.limit_policy, _LIMIT_POLICIES)


@dataclass(frozen=True, slots=True, kw_only=True)
class CommandRecord:
    """One call made on the driver.

    Attributes:
        t_s: time of the call (the driver's clock).
        op: ``connect`` | ``send`` | ``close_fingers`` | ``go_home`` | ``close``.
        requested: the values asked for (command units / thumb name), by DoF name.
        state: the hand position after the call.
        clamped: a value was outside its range and was clamped.
        refused: the command was refused (nothing moved).
    """

    t_s: float
    op: str
    requested: dict[str, Any] = field(default_factory=dict)
    state: ProsthesisState
    clamped: bool = False
    refused: bool = False


class SimulatedProsthesis:
    """Records commands, enforces limits; satisfies :class:`~byogg.hw.base.Prosthesis`.

    Args:
        config: limits and home pose.
        clock: returns the current time in seconds (default :func:`time.monotonic`).
    """

    def __init__(
        self, config: SimulatedProsthesisConfig | None = None, *, clock: Callable[[], float] | None = None
    ) -> None:
        self.config = config or SimulatedProsthesisConfig()
        self._clock = clock or time.monotonic
        self._connected = False
        self._state = self.home_state
        self._records: list[CommandRecord] = []

    # -- connection ------------------------------------------------------------------------
    @property
    def is_connected(self) -> bool:
        return self._connected

    def connect(self) -> None:
        """Connect (idempotent)."""
        if self._connected:
            return
        self._connected = True
        self._record("connect", {})

    def close(self) -> None:
        """Go home (if ``home_on_close``) and disconnect (idempotent)."""
        if not self._connected:
            return
        if self.config.home_on_close:
            self.go_home()
        self._record("close", {})
        self._connected = False

    def __enter__(self) -> SimulatedProsthesis:
        self.connect()
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # -- commands --------------------------------------------------------------------------
    def send(self, cmd: HandCommand, *, fingers: bool = False) -> None:
        """Move the wrist to ``cmd`` (and the fingers if ``fingers``).

        Raises:
            DeviceNotConnectedError: if not connected.
            InputError: on a non-finite value, or an out-of-range one with ``limit_policy="refuse"``.
        """
        self._require_connected("send")
        req: dict[str, Any] = {"wps_cmd": cmd.wps_cmd, "wfe_cmd": cmd.wfe_cmd}
        if fingers:
            req["fingers_cmd"] = cmd.fingers_cmd
        self._apply("send", req)

    def close_fingers(self, fingers_cmd: int, *, thumb: str | None = None) -> None:
        """Thumb pre-shape (if given), then fingers to ``fingers_cmd``.

        Raises:
            DeviceNotConnectedError: if not connected.
            InputError: on an unknown thumb pre-shape, a non-finite value, or an out-of-range
                one with ``limit_policy="refuse"``.
        """
        self._require_connected("close_fingers")
        req: dict[str, Any] = {"fingers_cmd": fingers_cmd}
        if thumb is not None:
            req["thumb"] = thumb
        self._apply("close_fingers", req)

    def go_home(self) -> None:
        """Open the fingers, wrist and thumb home.

        Raises:
            DeviceNotConnectedError: if not connected.
        """
        self._require_connected("go_home")
        self._state = self.home_state
        self._record("go_home", {})

    # -- inspection ------------------------------------------------------------------------
    @property
    def state(self) -> ProsthesisState:
        """Last commanded position."""
        return self._state

    @property
    def home_state(self) -> ProsthesisState:
        c = self.config
        return ProsthesisState(
            wps_cmd=c.home_wps_cmd, wfe_cmd=c.home_wfe_cmd, fingers_cmd=c.home_fingers_cmd, thumb=c.home_thumb
        )

    @property
    def is_home(self) -> bool:
        return self._state == self.home_state

    @property
    def records(self) -> tuple[CommandRecord, ...]:
        """Every call so far, in order."""
        return tuple(self._records)

    def clear_records(self) -> None:
        self._records.clear()

    # -- internals -------------------------------------------------------------------------
    def _require_connected(self, op: str) -> None:
        if not self._connected:
            raise DeviceNotConnectedError(
                f"SimulatedProsthesis.{op}: expected a connected device, got a disconnected one "
                "(call connect() or use it as a context manager)"
            )

    def _record(
        self, op: str, requested: dict[str, Any], *, clamped: bool = False, refused: bool = False
    ) -> None:
        self._records.append(
            CommandRecord(
                t_s=float(self._clock()),
                op=op,
                requested=requested,
                state=self._state,
                clamped=clamped,
                refused=refused,
            )
        )

    def _apply(self, op: str, req: dict[str, Any]) -> None:
        c = self.config
        ranges = {"wps_cmd": c.wps_cmd_range, "wfe_cmd": c.wfe_cmd_range, "fingers_cmd": c.fingers_cmd_range}
        new: dict[str, Any] = {}
        clamped: list[str] = []
        for name, value in req.items():
            try:
                if name == "thumb":
                    new[name] = check_thumb(value, c.thumb_preshapes)
                    continue
                new[name], was_clamped = limit_command(name, value, ranges[name], c.limit_policy)
            except InputError:
                self._record(op, req, refused=True)
                raise
            if was_clamped:
                clamped.append(f"{name}={value!r} -> {new[name]}")
        if clamped:
            logger.warning("SimulatedProsthesis.%s: clamped %s", op, ", ".join(clamped))
        s = self._state
        self._state = ProsthesisState(
            wps_cmd=new.get("wps_cmd", s.wps_cmd),
            wfe_cmd=new.get("wfe_cmd", s.wfe_cmd),
            fingers_cmd=new.get("fingers_cmd", s.fingers_cmd),
            thumb=new.get("thumb", s.thumb),
        )
        self._record(op, req, clamped=bool(clamped))


@PROSTHESIS.register(
    "simulated",
    config=SimulatedProsthesisConfig,
    summary="records commands with timestamps, enforces limits (clamp or refuse)",
)
def _make_simulated(cfg: SimulatedProsthesisConfig) -> SimulatedProsthesis:
    return SimulatedProsthesis(cfg)
