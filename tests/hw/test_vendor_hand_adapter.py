"""The example vendor adapter (examples/vendor_hand_adapter): driven directly, and found through its entry point.

Nothing is installed: the example's folder goes on ``sys.path`` and the entry point that its
``pyproject.toml`` declares is handed to the registry in place of the installed distributions'.
"""

from __future__ import annotations

import importlib
import sys
from importlib.metadata import EntryPoint
from pathlib import Path

import pytest
import tomllib

import byogg.registry
from byogg.errors import DeviceNotConnectedError, InputError
from byogg.hw.base import PROSTHESIS, Prosthesis
from byogg.types import HandCommand

EXAMPLE = Path(__file__).resolve().parents[2] / "examples" / "vendor_hand_adapter"
PYPROJECT = tomllib.loads((EXAMPLE / "pyproject.toml").read_text())
GROUP = "byogg.prosthesis"


def _cmd(wps, wfe, fingers=0):
    return HandCommand(wps_deg=0.0, wfe_deg=0.0, fingers=0.0, wps_cmd=wps, wfe_cmd=wfe, fingers_cmd=fingers)


@pytest.fixture()
def example(monkeypatch):
    """The example's folder on sys.path, its module not yet imported; afterwards its registration undone."""
    (name, module), = PYPROJECT["project"]["entry-points"][GROUP].items()
    assert PYPROJECT["tool"]["setuptools"]["py-modules"] == [module]
    assert module not in sys.modules and name not in PROSTHESIS._entries
    monkeypatch.syspath_prepend(str(EXAMPLE))
    yield name, module
    sys.modules.pop(module, None)
    if name in PROSTHESIS._entries:
        PROSTHESIS.unregister(name)


def test_the_registry_finds_the_entry_point(example, monkeypatch):
    name, module = example
    declared = [EntryPoint(name=name, value=module, group=GROUP)]

    def entry_points(*, group):
        return declared if group == GROUP else []

    monkeypatch.setattr(byogg.registry, "entry_points", entry_points)
    monkeypatch.setattr(PROSTHESIS, "_plugins_loaded", False)
    assert name == "acme_hand" and module not in sys.modules
    assert name in PROSTHESIS.names()  # the first lookup imports the module, which registers itself
    assert module in sys.modules
    hand = PROSTHESIS.create(name, device="lab-hand-1")
    assert isinstance(hand, Prosthesis) and not hand.is_connected and hand.sdk is None


def test_the_adapter_drives_the_vendor_sdk_within_the_limits(example):
    _, module = example
    acme = importlib.import_module(module)
    hand = acme.AcmeHand(acme.AcmeHandConfig(device="lab-hand-1"))
    assert isinstance(hand, Prosthesis)
    with hand:
        sdk = hand.sdk
        hand.send(_cmd(10, 60, 30))
        hand.send(_cmd(150, -5, 300), fingers=True)  # clamped before the SDK sees it
        hand.close_fingers(40, thumb="pinch")
        assert (hand.state.wps_cmd, hand.state.fingers_cmd, hand.state.thumb) == (100, 40, "pinch")
    assert not hand.is_connected
    assert sdk.calls == [
        ("open", "lab-hand-1"),
        ("move_wrist", 10, 60),
        ("move_wrist", 100, 0),
        ("move_fingers", 100, None),
        ("move_fingers", 40, acme.AcmeThumb.PINCH),
        ("move_home",),  # close() sends the hand home
        ("shutdown",),
    ]

    strict = acme.AcmeHand(acme.AcmeHandConfig(limit_policy="refuse"))
    with strict:
        n = len(strict.sdk.calls)
        with pytest.raises(InputError, match="wps_cmd"):
            strict.send(_cmd(-101, 50))
        with pytest.raises(InputError, match="fingers_cmd"):
            strict.send(_cmd(0, 50, 101), fingers=True)  # nothing sent, not even the wrist
        with pytest.raises(InputError, match="thumb"):
            strict.close_fingers(10, thumb="spock")
        assert len(strict.sdk.calls) == n


def test_sdk_failures_become_byogg_errors(example):
    _, module = example
    acme = importlib.import_module(module)

    with pytest.raises(DeviceNotConnectedError, match="cannot open ''"):
        acme.AcmeHand(acme.AcmeHandConfig(device="")).connect()

    class Refusing(acme.AcmeHandSdk):
        def move_wrist(self, rotation, flexion):
            super().move_wrist(rotation, flexion)
            return 7

    class Unplugged(acme.AcmeHandSdk):
        def move_home(self):
            raise acme.AcmeSdkError("link down")

    with acme.AcmeHand(sdk_factory=Refusing) as hand:
        with pytest.raises(InputError, match="expected status 0, got 7"):
            hand.send(_cmd(5, 50))
        assert hand.state == hand._home
    hand = acme.AcmeHand(sdk_factory=Unplugged)
    hand.connect()
    with pytest.raises(DeviceNotConnectedError, match="link down"):
        hand.close()
    assert not hand.is_connected  # released all the same
    with pytest.raises(DeviceNotConnectedError, match="disconnected"):
        hand.go_home()
