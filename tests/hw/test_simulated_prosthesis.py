"""SimulatedProsthesis: connection guard, recording, limits (clamp / refuse), registry."""

from __future__ import annotations

import pytest

from byogg.errors import ConfigError, DeviceNotConnectedError, InputError
from byogg.hw import PROSTHESIS, Prosthesis, ProsthesisState, SimulatedProsthesis, SimulatedProsthesisConfig
from byogg.types import HandCommand


def _cmd(wps: float, wfe: float, fingers: float) -> HandCommand:
    return HandCommand(wps_deg=0.0, wfe_deg=0.0, fingers=0.5, wps_cmd=wps, wfe_cmd=wfe, fingers_cmd=fingers)


class FakeClock:
    def __init__(self) -> None:
        self.t = 0.0

    def __call__(self) -> float:
        return self.t


def test_smoke_and_protocol() -> None:
    hand = SimulatedProsthesis()
    assert isinstance(hand, Prosthesis)
    assert not hand.is_connected and hand.is_home
    assert hand.state == ProsthesisState(wps_cmd=0, wfe_cmd=50, fingers_cmd=0, thumb="lateral")


@pytest.mark.parametrize(
    "call",
    [lambda h: h.send(_cmd(0, 50, 0)), lambda h: h.close_fingers(40), lambda h: h.go_home()],
)
def test_refuses_use_before_connect_and_after_close(call) -> None:
    hand = SimulatedProsthesis()
    with pytest.raises(DeviceNotConnectedError, match="connect"):
        call(hand)
    assert hand.records == () and hand.is_home  # nothing recorded, nothing moved
    hand.connect()
    call(hand)
    hand.close()
    n = len(hand.records)
    with pytest.raises(DeviceNotConnectedError):
        call(hand)
    assert len(hand.records) == n


def test_records_commands_with_timestamps() -> None:
    clock = FakeClock()
    hand = SimulatedProsthesis(clock=clock)
    hand.connect()
    clock.t = 1.25
    hand.send(_cmd(-40, 70, 55))
    assert hand.state == ProsthesisState(
        wps_cmd=-40, wfe_cmd=70, fingers_cmd=0, thumb="lateral"
    )  # wrist only
    clock.t = 3.25
    hand.close_fingers(55, thumb="pinch")
    clock.t = 8.25
    hand.go_home()
    clock.t = 9.0
    hand.send(_cmd(10, 20, 30), fingers=True)
    assert hand.state.fingers_cmd == 30
    ops = [(r.op, r.t_s) for r in hand.records]
    assert ops == [
        ("connect", 0.0),
        ("send", 1.25),
        ("close_fingers", 3.25),
        ("go_home", 8.25),
        ("send", 9.0),
    ]
    rec = hand.records[2]
    assert rec.requested == {"fingers_cmd": 55, "thumb": "pinch"}
    assert rec.state == ProsthesisState(wps_cmd=-40, wfe_cmd=70, fingers_cmd=55, thumb="pinch")
    assert hand.records[3].state == hand.home_state
    hand.clear_records()
    assert hand.records == ()


def test_clamps_out_of_range_commands(caplog) -> None:
    hand = SimulatedProsthesis()
    with hand:
        hand.send(_cmd(150, -5, 0))
        assert hand.state.wps_cmd == 100 and hand.state.wfe_cmd == 0
        assert hand.records[-1].clamped and not hand.records[-1].refused
        assert "clamped" in caplog.text
        hand.close_fingers(120.4)
        assert hand.state.fingers_cmd == 100
        hand.close_fingers(49.6)
        assert hand.state.fingers_cmd == 50 and not hand.records[-1].clamped  # rounded, in range


def test_refuse_policy_does_not_move() -> None:
    hand = SimulatedProsthesis(SimulatedProsthesisConfig(limit_policy="refuse", fingers_cmd_range=(0, 70)))
    with hand:
        hand.send(_cmd(-20, 60, 0))
        before = hand.state
        with pytest.raises(InputError, match=r"wfe_cmd: expected a command in 0\.\.100, got 101"):
            hand.send(_cmd(-30, 101, 0))  # wps valid, wfe not: nothing moves (atomic)
        with pytest.raises(InputError, match="fingers_cmd"):
            hand.close_fingers(95, thumb="pinch")
        assert hand.state == before
        assert [r.refused for r in hand.records[-2:]] == [True, True]


def test_bad_values_are_refused_in_any_policy() -> None:
    hand = SimulatedProsthesis()
    with hand:
        with pytest.raises(InputError, match="finite"):
            hand.close_fingers(float("nan"))
        with pytest.raises(InputError, match="thumb"):
            hand.close_fingers(40, thumb="claw")
        assert hand.is_home


def test_context_manager_goes_home_and_disconnects() -> None:
    hand = SimulatedProsthesis()
    with hand as h:
        assert h is hand and hand.is_connected
        hand.close_fingers(60)
    assert not hand.is_connected and hand.is_home
    assert [r.op for r in hand.records] == ["connect", "close_fingers", "go_home", "close"]
    hand2 = SimulatedProsthesis(SimulatedProsthesisConfig(home_on_close=False))
    with hand2:
        hand2.close_fingers(60)
    assert hand2.state.fingers_cmd == 60 and [r.op for r in hand2.records][-1] == "close"


def test_connect_and_close_are_idempotent() -> None:
    hand = SimulatedProsthesis()
    hand.close()
    hand.connect()
    hand.connect()
    hand.close()
    hand.close()
    assert [r.op for r in hand.records] == ["connect", "go_home", "close"]


@pytest.mark.parametrize(
    ("field", "value"),
    [
        ("wps_cmd_range", (100, -100)),
        ("wfe_cmd_range", (0.0, 100.0)),
        ("home_wfe_cmd", 120),
        ("home_thumb", "claw"),
        ("limit_policy", "ignore"),
    ],
)
def test_config_validation(field: str, value) -> None:
    with pytest.raises(ConfigError, match=rf"^{field}: expected .+, got "):
        SimulatedProsthesisConfig(**{field: value})


def test_registry() -> None:
    assert "simulated" in PROSTHESIS.names()
    hand = PROSTHESIS.create("simulated", limit_policy="refuse")
    assert isinstance(hand, SimulatedProsthesis) and hand.config.limit_policy == "refuse"
