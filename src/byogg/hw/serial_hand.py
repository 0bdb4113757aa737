"""A hand driver over a serial line (pyserial): a small ASCII protocol a firmware can implement.

Protocol (host -> hand, one command per line, ASCII, ``\\n``-terminated; integers in command units):

==========================  ===================================================================
``P``                        ping: answer ``OK`` (sent by :meth:`SerialProsthesis.connect`)
``W <wps_cmd> <wfe_cmd>``    move the wrist (pronation-supination, flexion-extension)
``F <fingers_cmd> <thumb>``  thumb pre-shape (``lateral`` | ``pinch`` | ``power``, or ``-`` = keep),
                             then the fingers (0 = open)
``H``                        home: fingers open, wrist and thumb home
==========================  ===================================================================

The hand answers every line with one line, within ``ack_timeout_s``: ``OK`` once it has accepted
the command, or ``ERR <text>`` if it refuses it. Lines it sends that start with ``#`` are comments
(logged, skipped). No answer in time, or any other answer, raises
:class:`~byogg.errors.DeviceNotConnectedError` (the hand's state is then unknown); ``ERR`` raises
:class:`~byogg.errors.InputError` with the hand's text. Input left over from an earlier command is
discarded before each command, so a late ``OK`` is never taken for the next command's answer.

Every value is checked against the limits of the config before anything is written
(:func:`~byogg.hw.limits.limit_command`: clamped or refused, like
:class:`~byogg.hw.simulated.SimulatedProsthesis`); a command whose values are refused sends
nothing. ``send(cmd, fingers=True)`` checks all three values first, then sends ``W`` and ``F``.
:meth:`SerialProsthesis.close` sends ``H`` (with ``home_on_close``) and releases the port even if
the hand does not answer.
"""

from __future__ import annotations

import dataclasses
import logging
import threading
import time
from dataclasses import dataclass
from typing import Any

from byogg.errors import DeviceNotConnectedError, InputError, require_package
from byogg.hw.base import PROSTHESIS, ProsthesisState
from byogg.hw.limits import check_thumb, limit_command
from byogg.hw.serial_port import PORT_ERRORS, open_port
from byogg.hw.simulated import SimulatedProsthesisConfig
from byogg.types import HandCommand
from byogg.validate import check_int, check_positive, fail

__all__ = ["SerialProsthesisConfig", "SerialProsthesis"]

logger = logging.getLogger(__name__)

_MAX_REPLY_BYTES = 256  # a longer line without a newline is not an answer of this protocol


@dataclass(frozen=True, slots=True, kw_only=True)
class SerialProsthesisConfig(SimulatedProsthesisConfig):
    """The serial port and timing; the limits and home pose are the fields of ``SimulatedProsthesisConfig``.

    Attributes:
        port: the serial device (``/dev/ttyACM0``: a USB microcontroller on Linux; ``COM3`` on Windows).
        baudrate: line speed in bits per second.
        ack_timeout_s: how long the hand has to answer one command.
        connect_timeout_s: how long :meth:`SerialProsthesis.connect` keeps pinging until ``OK``.
        boot_wait_s: wait this long after opening the port before the first ping (boards that reset
            when the port opens, e.g. an Arduino, need about 2 s).
    """

    port: str = "/dev/ttyACM0"
    baudrate: int = 115200
    ack_timeout_s: float = 0.25
    connect_timeout_s: float = 3.0
    boot_wait_s: float = 0.0

    def __post_init__(self) -> None:
        SimulatedProsthesisConfig.__post_init__(self)
        if not isinstance(self.port, str) or not self.port:
            fail("port", "a serial device path or name", self.port)
        check_int("baudrate", self.baudrate, min_value=1)
        check_positive("ack_timeout_s", self.ack_timeout_s)
        check_positive("connect_timeout_s", self.connect_timeout_s)
        check_positive("boot_wait_s", self.boot_wait_s, allow_zero=True)
        for thumb in self.thumb_preshapes:
            if not thumb or thumb == "-" or any(c.isspace() for c in thumb):
                fail("thumb_preshapes", "names without whitespace (and not '-')", self.thumb_preshapes)


class SerialProsthesis:
    """Drives a hand that speaks the line protocol above; satisfies :class:`~byogg.hw.base.Prosthesis`.

    Nothing is opened until :meth:`connect`. Thread-safe: one command and its answer at a time.

    Args:
        config: port, timing, limits and home pose.
    """

    def __init__(self, config: SerialProsthesisConfig | None = None) -> None:
        self.config = config or SerialProsthesisConfig()
        self._serial: Any = None
        self._lock = threading.RLock()
        self._state = self.home_state
        self._rx = bytearray()

    # -- connection ------------------------------------------------------------------------
    @property
    def is_connected(self) -> bool:
        return self._serial is not None

    def connect(self) -> None:
        """Open the port and ping the hand until it answers (idempotent).

        Raises:
            DeviceNotConnectedError: the port cannot be opened, or no ``OK`` within ``connect_timeout_s``.
        """
        with self._lock:
            if self._serial is not None:
                return
            c = self.config
            self._serial = open_port("serial hand", c.port, c.baudrate, timeout=0.01, write_timeout=c.ack_timeout_s)
            if c.boot_wait_s:
                time.sleep(c.boot_wait_s)
            deadline = time.monotonic() + c.connect_timeout_s
            while True:
                try:
                    self._command("P")
                    break
                except InputError:
                    self._release()
                    raise
                except DeviceNotConnectedError as exc:
                    if time.monotonic() >= deadline or self._serial is None:
                        self._release()
                        raise DeviceNotConnectedError(
                            f"serial hand on {c.port!r}: expected 'OK' to a ping within "
                            f"{c.connect_timeout_s:g} s, got none ({exc})"
                        ) from exc
                    time.sleep(0.05)  # a port that errors at once is not pinged in a busy loop
            self._state = self.home_state  # unknown until the first command; home is what close() restores
            logger.info("serial hand: connected on %s at %d baud", c.port, c.baudrate)

    def close(self) -> None:
        """Send the hand home (with ``home_on_close``) and release the port, even if the hand does not answer.

        Raises:
            DeviceNotConnectedError | InputError: going home failed (the port is released all the same).
        """
        with self._lock:
            if self._serial is None:
                return
            try:
                if self.config.home_on_close:
                    self.go_home()
            finally:
                self._release()

    def __enter__(self) -> SerialProsthesis:
        self.connect()
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # -- commands --------------------------------------------------------------------------
    def send(self, cmd: HandCommand, *, fingers: bool = False) -> None:
        """``W`` with the wrist commands (then ``F <fingers> -`` if ``fingers``); all values checked first.

        Raises:
            DeviceNotConnectedError: not connected, or no answer.
            InputError: a value is not finite or, with ``limit_policy="refuse"``, out of range; or the
                hand answered ``ERR``.
        """
        with self._lock:
            self._require_connected("send")
            wps = self._limit("wps_cmd", cmd.wps_cmd)
            wfe = self._limit("wfe_cmd", cmd.wfe_cmd)
            fing = self._limit("fingers_cmd", cmd.fingers_cmd) if fingers else None
            self._command(f"W {wps:d} {wfe:d}")
            self._state = dataclasses.replace(self._state, wps_cmd=wps, wfe_cmd=wfe)
            if fing is not None:
                self._command(f"F {fing:d} -")
                self._state = dataclasses.replace(self._state, fingers_cmd=fing)

    def close_fingers(self, fingers_cmd: int, *, thumb: str | None = None) -> None:
        """``F <fingers_cmd> <thumb>`` (thumb ``-`` when None).

        Raises:
            DeviceNotConnectedError: not connected, or no answer.
            InputError: an unknown thumb pre-shape, a refused value, or ``ERR`` from the hand.
        """
        with self._lock:
            self._require_connected("close_fingers")
            if thumb is not None:
                check_thumb(thumb, self.config.thumb_preshapes)
            fing = self._limit("fingers_cmd", fingers_cmd)
            self._command(f"F {fing:d} {thumb or '-'}")
            self._state = dataclasses.replace(self._state, fingers_cmd=fing, thumb=thumb or self._state.thumb)

    def go_home(self) -> None:
        """``H``: fingers open, wrist and thumb home.

        Raises:
            DeviceNotConnectedError: not connected, or no answer.
            InputError: ``ERR`` from the hand.
        """
        with self._lock:
            self._require_connected("go_home")
            self._command("H")
            self._state = self.home_state

    # -- inspection ------------------------------------------------------------------------
    @property
    def state(self) -> ProsthesisState:
        """The last position the hand acknowledged."""
        return self._state

    @property
    def home_state(self) -> ProsthesisState:
        c = self.config
        return ProsthesisState(
            wps_cmd=c.home_wps_cmd, wfe_cmd=c.home_wfe_cmd, fingers_cmd=c.home_fingers_cmd, thumb=c.home_thumb
        )

    # -- internals -------------------------------------------------------------------------
    def _require_connected(self, op: str) -> None:
        if self._serial is None:
            raise DeviceNotConnectedError(
                f"SerialProsthesis.{op}: expected a connected device, got a disconnected one "
                "(call connect() or use it as a context manager)"
            )

    def _limit(self, name: str, value: Any) -> int:
        c = self.config
        ranges = {"wps_cmd": c.wps_cmd_range, "wfe_cmd": c.wfe_cmd_range, "fingers_cmd": c.fingers_cmd_range}
        out, clamped = limit_command(name, value, ranges[name], c.limit_policy)
        if clamped:
            logger.warning("serial hand: clamped %s=%r -> %d", name, value, out)
        return out

    def _release(self) -> None:
        ser, self._serial = self._serial, None
        if ser is not None:
            try:
                ser.close()
            except PORT_ERRORS as exc:  # a port that is already gone
                logger.debug("serial hand: closing the port: %s", exc)

    def _command(self, line: str) -> None:
        """Write one command line and wait for its answer."""
        ser = self._serial
        try:
            ser.reset_input_buffer()
            self._rx.clear()
            ser.write(line.encode("ascii") + b"\n")
            ser.flush()
        except PORT_ERRORS as exc:
            raise DeviceNotConnectedError(f"serial hand: writing {line!r} failed: {exc}") from exc
        deadline = time.monotonic() + self.config.ack_timeout_s
        while True:
            reply = self._read_line(deadline)
            if reply is None:
                raise DeviceNotConnectedError(
                    f"serial hand: expected 'OK' to {line!r} within {self.config.ack_timeout_s:g} s, got no answer"
                )
            if reply.startswith("#"):
                logger.info("serial hand says: %s", reply[1:].strip())
                continue
            if reply == "OK":
                return
            if reply == "ERR" or reply.startswith("ERR "):
                raise InputError(f"serial hand refused {line!r}: {reply[3:].strip() or 'no reason given'}")
            raise DeviceNotConnectedError(f"serial hand: expected 'OK' or 'ERR <text>' to {line!r}, got {reply!r}")

    def _read_line(self, deadline: float) -> str | None:
        """The next answer line (stripped), or None at ``deadline``."""
        ser = self._serial
        while True:
            nl = self._rx.find(b"\n")
            if nl >= 0:
                raw = bytes(self._rx[:nl])
                del self._rx[: nl + 1]
                return raw.decode("ascii", errors="replace").strip()
            if len(self._rx) > _MAX_REPLY_BYTES:
                raise DeviceNotConnectedError(
                    f"serial hand: expected answer lines of at most {_MAX_REPLY_BYTES} bytes, got "
                    f"{bytes(self._rx[:40])!r}... (wrong baud rate?)"
                )
            if time.monotonic() >= deadline:
                return None
            try:
                chunk = ser.read(max(1, ser.in_waiting))
            except PORT_ERRORS as exc:
                raise DeviceNotConnectedError(f"serial hand: reading the answer failed: {exc}") from exc
            self._rx.extend(chunk)


@PROSTHESIS.register(
    "serial",
    config=SerialProsthesisConfig,
    extra="hw",
    requires=("serial",),
    summary="a hand over a serial line protocol (W/F/H, OK/ERR); limits checked before sending",
)
def _make_serial(cfg: SerialProsthesisConfig) -> SerialProsthesis:
    """The port is opened by ``connect()``, not here."""
    require_package("serial", "hw")
    return SerialProsthesis(cfg)
