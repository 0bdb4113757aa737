"""Hand driver interface: the prosthesis behind a connection.

A driver moves the real (or simulated) hand in *command units* (the integers the Hannes
firmware takes; authors: WPS -100..100, WFE 0..100, fingers 0 open .. ~100 closed, home
WPS 0 / WFE 50 / fingers 0 / thumb lateral). Every method except
``connect``/``close`` raises :class:`~byogg.errors.DeviceNotConnectedError` when the
driver is not connected. Drivers are context managers (``with driver: ...`` connects and,
on exit, sends the hand home and disconnects).

The controller (``byogg.control``) uses ``send``, ``close_fingers`` and ``go_home`` only, and
does not import this module (stages are independent); any object with those methods works.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol, runtime_checkable

from byogg.registry import Registry
from byogg.types import HandCommand

__all__ = ["Prosthesis", "ProsthesisState", "PROSTHESIS", "THUMB_PRESHAPES"]

THUMB_PRESHAPES: tuple[str, ...] = ("lateral", "pinch", "power")
"""Thumb pre-shapes of the Hannes hand (``move_thumb_lateral/pinch/power`` in the authors' API)."""


@dataclass(frozen=True, slots=True, kw_only=True)
class ProsthesisState:
    """Last commanded position of the hand, in command units.

    Attributes:
        wps_cmd: wrist pronation-supination command.
        wfe_cmd: wrist flexion-extension command.
        fingers_cmd: finger closure command (0 = open).
        thumb: thumb pre-shape name.
    """

    wps_cmd: int
    wfe_cmd: int
    fingers_cmd: int
    thumb: str


@runtime_checkable
class Prosthesis(Protocol):
    """A hand driver (simulated, or the real hand behind an adapter)."""

    @property
    def is_connected(self) -> bool:
        """Whether commands can be sent."""
        ...

    def connect(self) -> None:
        """Open the connection (idempotent)."""
        ...

    def close(self) -> None:
        """Send the hand home (where the driver's config says so) and disconnect (idempotent)."""
        ...

    def __enter__(self) -> Prosthesis: ...

    def __exit__(self, *exc: object) -> None: ...

    def send(self, cmd: HandCommand, *, fingers: bool = False) -> None:
        """Move the wrist to ``cmd.wps_cmd``, ``cmd.wfe_cmd`` (and the fingers to
        ``cmd.fingers_cmd`` if ``fingers``; by default they stay as they are, because the
        controller closes them later with :meth:`close_fingers`)."""
        ...

    def close_fingers(self, fingers_cmd: int, *, thumb: str | None = None) -> None:
        """Apply the thumb pre-shape ``thumb`` (if not None), then close the fingers to ``fingers_cmd``."""
        ...

    def go_home(self) -> None:
        """Open the fingers and send the wrist (and thumb) home."""
        ...


PROSTHESIS: Registry[Prosthesis] = Registry("prosthesis")
"""Registry of hand drivers (``simulated``; the real hand plugs in through entry point ``byogg.prosthesis``)."""
