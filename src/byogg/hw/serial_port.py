"""Opening a serial port (pyserial, the ``hw`` extra) and the errors a vanished port raises.

pyserial reports a port that went away (unplugged, its other end closed) with
``serial.SerialException`` (an ``OSError``), a plain ``OSError`` (``in_waiting``) or, on POSIX,
``termios.error`` (``reset_input_buffer``, which is not an ``OSError``): :data:`PORT_ERRORS` holds
them all, for drivers to turn into :class:`~byogg.errors.DeviceNotConnectedError`.
"""

from __future__ import annotations

from typing import Any

from byogg.errors import DeviceNotConnectedError, require_package

try:
    import termios

    PORT_ERRORS: tuple[type[BaseException], ...] = (OSError, termios.error)
except ImportError:  # pragma: no cover - Windows
    PORT_ERRORS = (OSError,)

__all__ = ["PORT_ERRORS", "open_port"]


def open_port(what: str, port: str, baudrate: int, **kwargs: Any) -> Any:
    """``serial.Serial(port, baudrate, **kwargs)``, open.

    Args:
        what: the device, for the message (``"serial hand"``).
        port: the device path or name.
        baudrate: bits per second.
        **kwargs: more ``serial.Serial`` arguments (``timeout``, ``write_timeout``).

    Raises:
        MissingDependencyError: pyserial is not installed (names the ``hw`` extra).
        DeviceNotConnectedError: the port cannot be opened.
    """
    serial = require_package("serial", "hw")
    try:
        return serial.Serial(port, baudrate, **kwargs)
    except (*PORT_ERRORS, ValueError) as exc:
        raise DeviceNotConnectedError(f"{what}: cannot open port {port!r}: {exc}") from exc
