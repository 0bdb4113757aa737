"""A hand adapter plug-in: a vendor's hand SDK behind byogg's ``Prosthesis`` protocol.

``AcmeHandSdk`` is a made-up vendor API, standing in for the vendor's own Python package (for
the Hannes hand that is the vendor's API, which is not public; its calls are ``connect()``,
``move_wristPS(int)``, ``move_wristFE(int)``, ``move_hand(int)``, ``move_thumb_lateral()`` ... in
the authors' code). Here it keeps its state in memory and records every call, so the example
runs without a hand. ``AcmeHand`` is the adapter a lab writes: it

1. checks every value against the limits of its config (the same fields and policies as
   ``byogg.hw.simulated.SimulatedProsthesis``) *before* calling the SDK, so nothing outside them
   reaches the hand, whatever the caller sends;
2. maps byogg's command units and thumb names onto the SDK's calls;
3. turns the SDK's failures into byogg's errors (``DeviceNotConnectedError`` when the hand is
   gone, ``InputError`` when it refuses a command), which the live loop answers with the safe state;
4. sends the hand home on ``close()``.

The module registers ``acme_hand`` in ``byogg.hw.base.PROSTHESIS`` when imported; the package's
``pyproject.toml`` names this module under the ``byogg.prosthesis`` entry point, so installing it
(``pip install -e examples/vendor_hand_adapter``) is all byogg needs: ``byogg list prosthesis``
shows ``acme_hand``, and ``[live] hand = "acme_hand"`` (or ``--hand acme_hand``) drives it.
"""

from __future__ import annotations

import enum
import logging
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from byogg.errors import DeviceNotConnectedError, InputError
from byogg.hw.base import PROSTHESIS, ProsthesisState
from byogg.hw.limits import check_thumb, limit_command
from byogg.hw.simulated import SimulatedProsthesisConfig
from byogg.types import HandCommand

logger = logging.getLogger(__name__)


# -- the made-up vendor SDK (replace by `import <vendor package>`) ----------------------------------


class AcmeSdkError(Exception):
    """What the vendor SDK raises when the hand cannot be reached."""


class AcmeThumb(enum.IntEnum):
    """The SDK's thumb pre-shapes."""

    LATERAL = 0
    PINCH = 1
    POWER = 2


class AcmeHandSdk:
    """The vendor's hand object: open/shutdown, moves that return a status code (0 = accepted)."""

    def __init__(self, device: str) -> None:
        self.device = device
        self.calls: list[tuple[Any, ...]] = []
        self.is_open = False

    def open(self) -> None:
        if not self.device:
            raise AcmeSdkError("no hand on ''")
        self.is_open = True
        self.calls.append(("open", self.device))

    def shutdown(self) -> None:
        self.is_open = False
        self.calls.append(("shutdown",))

    def move_wrist(self, rotation: int, flexion: int) -> int:
        self.calls.append(("move_wrist", rotation, flexion))
        return 0

    def move_fingers(self, closure: int, thumb: AcmeThumb | None = None) -> int:
        self.calls.append(("move_fingers", closure, thumb))
        return 0

    def move_home(self) -> int:
        self.calls.append(("move_home",))
        return 0


# -- the adapter --------------------------------------------------------------------------------------

_THUMBS = {"lateral": AcmeThumb.LATERAL, "pinch": AcmeThumb.PINCH, "power": AcmeThumb.POWER}


@dataclass(frozen=True, slots=True, kw_only=True)
class AcmeHandConfig(SimulatedProsthesisConfig):
    """The SDK's device name; the limits and home pose are the fields of ``SimulatedProsthesisConfig``.

    Attributes:
        device: what the SDK opens (a serial port, a Bluetooth name, ...).
    """

    device: str = "demo"


class AcmeHand:
    """The Acme hand as a byogg ``Prosthesis``.

    Args:
        config: the device and the limits.
        sdk_factory: makes the SDK object from the device name (default: ``AcmeHandSdk``).
    """

    def __init__(self, config: AcmeHandConfig | None = None, *,
                 sdk_factory: Callable[[str], AcmeHandSdk] = AcmeHandSdk) -> None:
        self.config = config or AcmeHandConfig()
        self._sdk_factory = sdk_factory
        self.sdk: AcmeHandSdk | None = None
        self._state = self._home

    @property
    def _home(self) -> ProsthesisState:
        c = self.config
        return ProsthesisState(wps_cmd=c.home_wps_cmd, wfe_cmd=c.home_wfe_cmd, fingers_cmd=c.home_fingers_cmd,
                               thumb=c.home_thumb)

    @property
    def state(self) -> ProsthesisState:
        """The last position the hand accepted."""
        return self._state

    @property
    def is_connected(self) -> bool:
        return self.sdk is not None

    def connect(self) -> None:
        if self.sdk is not None:
            return
        sdk = self._sdk_factory(self.config.device)
        try:
            sdk.open()
        except AcmeSdkError as exc:
            raise DeviceNotConnectedError(f"acme_hand: cannot open {self.config.device!r}: {exc}") from exc
        self.sdk = sdk

    def close(self) -> None:
        if self.sdk is None:
            return
        try:
            if self.config.home_on_close:
                self.go_home()
        finally:
            sdk, self.sdk = self.sdk, None
            sdk.shutdown()

    def __enter__(self) -> AcmeHand:
        self.connect()
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def send(self, cmd: HandCommand, *, fingers: bool = False) -> None:
        sdk = self._sdk("send")
        wps = self._limit("wps_cmd", cmd.wps_cmd)  # every value checked before anything is sent
        wfe = self._limit("wfe_cmd", cmd.wfe_cmd)
        fing = self._limit("fingers_cmd", cmd.fingers_cmd) if fingers else None
        self._call("move_wrist", sdk.move_wrist, wps, wfe)
        self._state = ProsthesisState(wps_cmd=wps, wfe_cmd=wfe, fingers_cmd=self._state.fingers_cmd,
                                      thumb=self._state.thumb)
        if fing is not None:
            self._call("move_fingers", sdk.move_fingers, fing)
            self._state = ProsthesisState(wps_cmd=wps, wfe_cmd=wfe, fingers_cmd=fing, thumb=self._state.thumb)

    def close_fingers(self, fingers_cmd: int, *, thumb: str | None = None) -> None:
        sdk = self._sdk("close_fingers")
        if thumb is not None:
            check_thumb(thumb, self.config.thumb_preshapes)
        fing = self._limit("fingers_cmd", fingers_cmd)
        self._call("move_fingers", sdk.move_fingers, fing, None if thumb is None else _THUMBS[thumb])
        s = self._state
        self._state = ProsthesisState(wps_cmd=s.wps_cmd, wfe_cmd=s.wfe_cmd, fingers_cmd=fing, thumb=thumb or s.thumb)

    def go_home(self) -> None:
        sdk = self._sdk("go_home")
        self._call("move_home", sdk.move_home)
        self._state = self._home

    # -- internals ----------------------------------------------------------------------------------
    def _sdk(self, op: str) -> AcmeHandSdk:
        if self.sdk is None:
            raise DeviceNotConnectedError(f"acme_hand.{op}: expected a connected hand, got a disconnected one")
        return self.sdk

    def _limit(self, name: str, value: Any) -> int:
        c = self.config
        ranges = {"wps_cmd": c.wps_cmd_range, "wfe_cmd": c.wfe_cmd_range, "fingers_cmd": c.fingers_cmd_range}
        out, clamped = limit_command(name, value, ranges[name], c.limit_policy)
        if clamped:
            logger.warning("acme_hand: clamped %s=%r -> %d", name, value, out)
        return out

    @staticmethod
    def _call(what: str, fn: Callable[..., int], *args: Any) -> None:
        try:
            status = fn(*args)
        except AcmeSdkError as exc:
            raise DeviceNotConnectedError(f"acme_hand: {what}{args} failed: {exc}") from exc
        if status != 0:
            raise InputError(f"acme_hand: {what}{args}: expected status 0, got {status}")


@PROSTHESIS.register("acme_hand", config=AcmeHandConfig, summary="example adapter: the made-up Acme hand SDK")
def _make_acme(cfg: AcmeHandConfig) -> AcmeHand:
    """The SDK is opened by ``connect()``, not here."""
    return AcmeHand(cfg)
