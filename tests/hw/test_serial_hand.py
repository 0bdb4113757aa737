"""The serial hand driver against a fake firmware on a pseudo-terminal pair (os.openpty).

The driver opens the pty's slave side by name, as it would open /dev/ttyACM0; a thread on the master
side plays the firmware: it reads command lines, records them (the wire) and answers them.
"""

from __future__ import annotations

import os
import re
import select
import threading
import time

import numpy as np
import pytest

pytest.importorskip("serial")

from byogg.errors import ConfigError, DeviceNotConnectedError, InputError  # noqa: E402
from byogg.hw.base import PROSTHESIS, Prosthesis  # noqa: E402
from byogg.hw.serial_hand import SerialProsthesis, SerialProsthesisConfig  # noqa: E402
from byogg.hw.simulated import SimulatedProsthesisConfig  # noqa: E402
from byogg.types import HandCommand  # noqa: E402


class FakeFirmware:
    """Answers the protocol on the master side of a pty; stops by itself after ``life_s``.

    ``answer(line) -> (reply | None, delay_s)`` decides what to send back (None: stay silent).
    """

    def __init__(self, answer=None, *, life_s: float = 10.0) -> None:
        self.master, self.slave = os.openpty()
        self.port = os.ttyname(self.slave)
        self.wire: list[str] = []
        self.answer = answer or (lambda line: ("OK", 0.0))
        self._stop = threading.Event()
        self._deadline = time.monotonic() + life_s
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def _run(self) -> None:
        buf = b""
        while not self._stop.is_set() and time.monotonic() < self._deadline:
            ready, _, _ = select.select([self.master], [], [], 0.02)
            if not ready:
                continue
            try:
                buf += os.read(self.master, 1024)
            except OSError:
                return
            while b"\n" in buf:
                raw, buf = buf.split(b"\n", 1)
                line = raw.decode("ascii")
                self.wire.append(line)
                reply, delay_s = self.answer(line)
                if reply is None:
                    continue
                if delay_s:
                    threading.Timer(delay_s, self._write, (reply,)).start()
                else:
                    self._write(reply)

    def _write(self, reply: str) -> None:
        try:
            os.write(self.master, reply.encode("ascii") + b"\n")
        except OSError:
            pass

    def close(self) -> None:
        if self._stop.is_set():
            return
        self._stop.set()
        self._thread.join(timeout=2.0)
        for fd in (self.master, self.slave):
            try:
                os.close(fd)
            except OSError:
                pass


@pytest.fixture()
def firmware():
    made = []

    def make(answer=None, **kw):
        fw = FakeFirmware(answer, **kw)
        made.append(fw)
        return fw

    yield make
    for fw in made:
        fw.close()


def _hand(fw, **kw) -> SerialProsthesis:
    kw.setdefault("ack_timeout_s", 0.2)
    kw.setdefault("connect_timeout_s", 0.5)
    return SerialProsthesis(SerialProsthesisConfig(port=fw.port, **kw))


def _cmd(wps, wfe, fingers=0):
    return HandCommand(wps_deg=0.0, wfe_deg=0.0, fingers=0.0, wps_cmd=wps, wfe_cmd=wfe, fingers_cmd=fingers)


def test_smoke_the_protocol_on_the_wire(firmware):
    fw = firmware()
    hand = _hand(fw)
    assert isinstance(hand, Prosthesis) and not hand.is_connected
    with hand:
        assert hand.is_connected
        hand.send(_cmd(10, 60, 30))
        hand.send(_cmd(-20, 40, 30), fingers=True)
        hand.close_fingers(45, thumb="pinch")
        assert (hand.state.wps_cmd, hand.state.wfe_cmd, hand.state.fingers_cmd, hand.state.thumb) == (
            -20, 40, 45, "pinch")
        hand.go_home()
        assert hand.state == hand.home_state
    assert not hand.is_connected
    assert fw.wire == ["P", "W 10 60", "W -20 40", "F 30 -", "F 45 pinch", "H", "H"]


def test_the_defaults_are_the_simulated_hands_limits_and_create_opens_nothing():
    sim, ser = SimulatedProsthesisConfig(), SerialProsthesisConfig()
    for name in ("wps_cmd_range", "wfe_cmd_range", "fingers_cmd_range", "home_wps_cmd", "home_wfe_cmd",
                 "home_fingers_cmd", "home_thumb", "thumb_preshapes", "limit_policy", "home_on_close"):
        assert getattr(ser, name) == getattr(sim, name)
    hand = PROSTHESIS.create("serial")  # /dev/ttyACM0 is not touched until connect()
    assert isinstance(hand, Prosthesis) and not hand.is_connected
    with pytest.raises(DeviceNotConnectedError, match="not connected|disconnected"):
        hand.go_home()


@pytest.mark.parametrize("bad, match", [
    ({"port": ""}, "port"),
    ({"baudrate": 0}, "baudrate"),
    ({"ack_timeout_s": 0.0}, "ack_timeout_s"),
    ({"wps_cmd_range": (10, -10)}, "wps_cmd_range"),
    ({"thumb_preshapes": ("lateral", "my thumb"), "home_thumb": "lateral"}, "thumb_preshapes"),
    ({"limit_policy": "ignore"}, "limit_policy"),
])
def test_exception_bad_config_names_the_field(bad, match):
    with pytest.raises(ConfigError, match=match):
        SerialProsthesisConfig(**bad)


def test_out_of_limit_commands_never_reach_the_wire(firmware):
    fw = firmware()
    with _hand(fw) as hand:  # clamp (default)
        hand.send(_cmd(150, -20, 500), fingers=True)
        hand.close_fingers(-3)
    with _hand(fw, limit_policy="refuse") as hand:
        n = len(fw.wire)
        with pytest.raises(InputError, match=r"wps_cmd: expected a command in -100\.\.100, got 101"):
            hand.send(_cmd(101, 50))
        with pytest.raises(InputError, match="fingers_cmd"):  # the wrist is in range: nothing is sent either
            hand.send(_cmd(0, 50, 101), fingers=True)
        with pytest.raises(InputError, match="finite"):
            hand.send(_cmd(float("nan"), 50))
        with pytest.raises(InputError, match="thumb"):
            hand.close_fingers(10, thumb="spock")
        assert fw.wire[n:] == [] and hand.state == hand.home_state
    assert fw.wire[:5] == ["P", "W 100 0", "F 100 -", "F 0 -", "H"]

    # random commands, far outside the ranges: every line on the wire is inside them
    rng = np.random.default_rng(0)
    with _hand(fw) as hand:
        for _ in range(100):
            wps, wfe, fing = (int(v) for v in rng.integers(-400, 400, size=3))
            hand.send(_cmd(wps, wfe, fing), fingers=bool(rng.integers(2)))
    for line in fw.wire:
        if m := re.fullmatch(r"W (-?\d+) (-?\d+)", line):
            assert -100 <= int(m[1]) <= 100 and 0 <= int(m[2]) <= 100, line
        elif m := re.fullmatch(r"F (-?\d+) (\S+)", line):
            assert 0 <= int(m[1]) <= 100 and m[2] in ("-", "lateral", "pinch", "power"), line
        else:
            assert line in ("P", "H"), line


def test_a_missing_ack_raises_and_err_is_an_input_error(firmware):
    def answer(line):
        if line.startswith("W 1 "):
            return None, 0.0  # silent
        if line.startswith("W 2 "):
            return "ERR wrist overheated", 0.0
        if line.startswith("W 3 "):
            return "WHAT", 0.0
        return "OK", 0.0

    fw = firmware(answer)
    hand = _hand(fw, ack_timeout_s=0.15)
    with hand:
        t0 = time.monotonic()
        with pytest.raises(DeviceNotConnectedError, match=r"expected 'OK' to 'W 1 50' within 0\.15 s"):
            hand.send(_cmd(1, 50))
        assert 0.14 < time.monotonic() - t0 < 1.0
        with pytest.raises(InputError, match="refused 'W 2 50': wrist overheated"):
            hand.send(_cmd(2, 50))
        with pytest.raises(DeviceNotConnectedError, match="got 'WHAT'"):
            hand.send(_cmd(3, 50))
        assert hand.state == hand.home_state  # nothing acknowledged, nothing assumed
        hand.send(_cmd(4, 50))
        assert hand.state.wps_cmd == 4


def test_a_late_ok_is_not_taken_for_the_next_answer(firmware):
    def answer(line):
        if line.startswith("W"):
            return "OK", 0.3  # after the driver gave up
        if line == "H":
            return "ERR not now", 0.0
        return "OK", 0.0

    fw = firmware(answer)
    hand = _hand(fw, ack_timeout_s=0.1, home_on_close=False)
    with hand:
        with pytest.raises(DeviceNotConnectedError):
            hand.send(_cmd(5, 50))
        time.sleep(0.35)  # the late OK has arrived
        with pytest.raises(InputError, match="not now"):
            hand.go_home()


def test_comment_lines_are_skipped(firmware):
    fw = firmware(lambda line: ("# booting\nOK", 0.0))
    with _hand(fw) as hand:
        hand.send(_cmd(7, 50))
        assert hand.state.wps_cmd == 7


def test_close_sends_home_and_releases_the_port_even_without_an_answer(firmware):
    fw = firmware(lambda line: (None, 0.0) if line == "H" else ("OK", 0.0))
    hand = _hand(fw)
    hand.connect()
    hand.connect()  # idempotent
    hand.send(_cmd(30, 70))
    with pytest.raises(DeviceNotConnectedError, match="'H'"):
        hand.close()
    assert not hand.is_connected and fw.wire == ["P", "W 30 70", "H"]
    hand.close()  # idempotent

    fw2 = firmware()
    with _hand(fw2, home_on_close=False):
        pass
    assert fw2.wire == ["P"]


def test_connect_fails_clearly(firmware, tmp_path):
    with pytest.raises(DeviceNotConnectedError, match="cannot open port"):
        SerialProsthesis(SerialProsthesisConfig(port=str(tmp_path / "no_such_tty"))).connect()
    fw = firmware(lambda line: (None, 0.0))
    hand = _hand(fw, connect_timeout_s=0.3, ack_timeout_s=0.1)
    t0 = time.monotonic()
    with pytest.raises(DeviceNotConnectedError, match=r"expected 'OK' to a ping within 0\.3 s"):
        hand.connect()
    assert time.monotonic() - t0 < 1.5 and not hand.is_connected
    assert len(fw.wire) >= 2 and set(fw.wire) == {"P"}  # it kept pinging


def test_a_vanished_device_is_not_connected(firmware):
    fw = firmware()
    hand = _hand(fw)
    hand.connect()
    fw.close()  # the device is unplugged: the pty's master side goes away
    with pytest.raises(DeviceNotConnectedError):
        hand.send(_cmd(0, 50))
    with pytest.raises(DeviceNotConnectedError):
        hand.close()
    assert not hand.is_connected
