"""The LSL EMG source against a real pylsl StreamOutlet in the same process, on loopback only.

LSL finds streams by UDP multicast and broadcast on the local network. These tests never send a
packet beyond loopback: the LSL part runs in a subprocess (this file again, under pytest, with
``BYOGG_LSL_LOOPBACK_CHILD=1``) whose environment names a liblsl config file (``LSLAPICFG``,
which liblsl reads before any other config file) restricting LSL to this machine:

- ``[ports] IPv6 = disable``: IPv4 only (no IPv6 multicast groups);
- ``[multicast] ResolveScope = machine``, ``AddressesOverride = {127.0.0.1}``, ``TTLOverride = 0``:
  resolve queries go to 127.0.0.1 only (no broadcast, no multicast group joined), and
  ``Interfaces = {127.0.0.1}``, ``ListenAddress = 127.0.0.1``: sent from and answered on loopback;
- ``[lab] KnownPeers = {127.0.0.1}``: unicast queries to this machine only; ``SessionID`` unique
  per run, so no other LSL stream on the machine is ever seen.

Before the first outlet or resolve, the child checks in liblsl's own log that this file was the
config it loaded (creating a ``StreamInfo`` loads the config and sends nothing), and stops otherwise.
"""

from __future__ import annotations

import math
import os
import subprocess
import sys
import tempfile
import time
import uuid
from pathlib import Path

import pytest

from byogg.errors import ConfigError, DeviceNotConnectedError
from byogg.hw.emg.lsl import LslEmg, LslEmgConfig
from byogg.hw.sources import EMG, EmgSource

CHILD = os.environ.get("BYOGG_LSL_LOOPBACK_CHILD") == "1"
child_only = pytest.mark.skipif(not CHILD, reason="runs in the loopback-only subprocess of test_lsl_on_loopback")
N_CHILD_TESTS = 6

LSL_API_CFG = """\
[ports]
IPv6 = disable

[multicast]
ResolveScope = machine
AddressesOverride = {{127.0.0.1}}
TTLOverride = 0
Interfaces = {{127.0.0.1}}
ListenAddress = 127.0.0.1

[lab]
KnownPeers = {{127.0.0.1}}
SessionID = {session_id}

[log]
level = 0
"""


# -- without LSL (no network) -----------------------------------------------------------------------


def test_smoke_created_from_the_registry_without_touching_the_network():
    src = EMG.create("lsl")
    assert isinstance(src, EmgSource) and src.config.stream_type == "EMG"
    with pytest.raises(DeviceNotConnectedError, match="closed"):
        src.read()
    src.close()


@pytest.mark.parametrize("bad, match", [
    ({"stream_name": "", "stream_type": ""}, "stream_name"),
    ({"open_channel": 0, "close_channel": 0}, "close_channel"),
    ({"open_channel": -1}, "open_channel"),
    ({"resolve_timeout_s": 0.0}, "resolve_timeout_s"),
    ({"max_buffer_s": 0}, "max_buffer_s"),
    ({"open_gain": math.inf}, "open_gain"),
])
def test_exception_bad_config_names_the_field(bad, match):
    with pytest.raises(ConfigError, match=match):
        LslEmgConfig(**bad)


@pytest.mark.skipif(CHILD, reason="the parent of the loopback-only run")
def test_lsl_on_loopback(tmp_path):
    pytest.importorskip("pylsl")
    cfg = tmp_path / "lsl_api.cfg"
    cfg.write_text(LSL_API_CFG.format(session_id=f"byogg-test-{uuid.uuid4().hex}"))
    env = {**os.environ, "LSLAPICFG": str(cfg), "BYOGG_LSL_LOOPBACK_CHILD": "1"}
    cmd = [sys.executable, "-m", "pytest", "-q", "-s", "-p", "no:cacheprovider", "-k", "child", __file__]
    r = subprocess.run(cmd, env=env, cwd=tmp_path, capture_output=True, text=True, timeout=120)
    out = r.stdout + r.stderr
    assert r.returncode == 0, out[-4000:]
    assert f"{N_CHILD_TESTS} passed" in out, out[-4000:]
    assert f"Configuration loaded from {cfg}" in out, out[-4000:]


# -- in the child: a real outlet and inlet, on loopback ---------------------------------------------


@pytest.fixture(scope="module")
def lsl():
    """pylsl, once liblsl is known to have loaded the loopback-only config (else the run stops)."""
    cfg = os.environ["LSLAPICFG"]
    text = Path(cfg).read_text()
    if "ResolveScope = machine" not in text or "AddressesOverride = {127.0.0.1}" not in text:
        pytest.exit(f"{cfg} does not restrict LSL to loopback; stopping before any LSL traffic", returncode=3)
    log = tempfile.TemporaryFile()
    os.dup2(log.fileno(), 2)  # liblsl logs to fd 2
    pylsl = pytest.importorskip("pylsl")
    pylsl.StreamInfo("preflight", "none", 1, 0.0, pylsl.cf_float32, "preflight")  # loads the config
    log.seek(0)
    loaded = log.read().decode(errors="replace")
    if f"Configuration loaded from {cfg}" not in loaded or "ERR" in loaded:
        pytest.exit(f"liblsl did not load {cfg}; stopping before any LSL traffic:\n{loaded}", returncode=3)
    print(loaded)
    yield pylsl
    log.seek(0)
    print(log.read().decode(errors="replace"))


def _outlet(pylsl, name, *, n_channels=4, stream_type="EMG"):
    info = pylsl.StreamInfo(name, stream_type, n_channels, 100.0, pylsl.cf_float32, f"{name}-src")
    return pylsl.StreamOutlet(info)


class ShiftedClock:
    """A session clock 1000 s ahead of time.monotonic (so the offset mapping is exercised)."""

    def __call__(self) -> float:
        return time.monotonic() + 1000.0


def _read_all(src, n, timeout_s=3.0):
    out = []
    deadline = time.monotonic() + timeout_s
    while len(out) < n and time.monotonic() < deadline:
        out.extend(src.read())
        time.sleep(0.005)
    return out


@child_only
def test_child_samples_channels_and_times(lsl):
    outlet = _outlet(lsl, "byogg_emg_a")
    clock = ShiftedClock()
    src = LslEmg(LslEmgConfig(stream_name="byogg_emg_a", open_channel=2, close_channel=1, open_gain=2.0,
                              resolve_timeout_s=3.0, max_buffer_s=60))  # 6000 samples at 100 Hz
    src.open(clock)
    assert "byogg_emg_a" in src.stream and src.offset_error_s < 1e-3
    assert abs(src.time_correction_s) < 1e-3  # the same machine
    pushed_at = []
    for k in range(50):
        outlet.push_sample([9.0, 0.01 * k, 0.02 * k, 9.0], lsl.local_clock())
        pushed_at.append(clock())
        time.sleep(0.002)
    got = _read_all(src, 50)
    assert len(got) == 50
    for k, s in enumerate(got):
        assert s.open == pytest.approx(2.0 * 0.02 * k, abs=1e-6) and s.close == pytest.approx(0.01 * k, abs=1e-6)
    errors_ms = [1000 * (s.t_s - t) for s, t in zip(got, pushed_at, strict=True)]
    print(f"LSL mapping error (ms): min {min(errors_ms):.3f} max {max(errors_ms):.3f}")
    assert max(abs(e) for e in errors_ms) < 2.0
    # every chunk: more than one pull_chunk's worth waiting, all returned by one read()
    outlet.push_chunk([[0.0, 1.0, 2.0, 3.0]] * 2500)
    time.sleep(0.5)  # on loopback they arrive within milliseconds
    assert len(src.read()) == 2500
    assert src.read() == []
    src.close()
    src.close()


@child_only
def test_child_found_by_type_and_nan_samples_skipped(lsl):
    outlet = _outlet(lsl, "byogg_emg_b", n_channels=2, stream_type="EMG_B")
    with LslEmg(LslEmgConfig(stream_type="EMG_B", resolve_timeout_s=3.0)) as src:
        outlet.push_chunk([[1.0, 2.0], [math.nan, 2.0], [3.0, 4.0]])
        got = _read_all(src, 2, timeout_s=2.0)
        assert [(s.open, s.close) for s in got] == [(2.0, 1.0), (4.0, 3.0)]  # open = channel 1 by default
        assert src.skipped == 1


@child_only
def test_child_not_found_names_what_was_searched(lsl):
    t0 = time.monotonic()
    with pytest.raises(DeviceNotConnectedError, match=r"stream with name 'no_such_stream' and type 'EMG'"):
        LslEmg(LslEmgConfig(stream_name="no_such_stream", resolve_timeout_s=0.3)).open(time.monotonic)
    assert time.monotonic() - t0 < 2.0


@child_only
def test_child_a_channel_beyond_the_stream(lsl):
    _outlet_keepalive = _outlet(lsl, "byogg_emg_c", n_channels=2)
    with pytest.raises(ConfigError, match="below the stream's 2 channels"):
        LslEmg(LslEmgConfig(stream_name="byogg_emg_c", open_channel=2, resolve_timeout_s=3.0)).open(time.monotonic)
    del _outlet_keepalive


@child_only
def test_child_a_lost_stream_is_not_connected(lsl):
    outlet = _outlet(lsl, "byogg_emg_d")
    src = LslEmg(LslEmgConfig(stream_name="byogg_emg_d", stall_s=0.0, resolve_timeout_s=3.0))
    src.open(time.monotonic)
    outlet.push_sample([0.0, 1.0, 2.0, 3.0])
    assert len(_read_all(src, 1)) == 1
    del outlet  # the amplifier's program ends
    t0 = time.monotonic()
    with pytest.raises(DeviceNotConnectedError, match="was lost"):
        while time.monotonic() - t0 < 5.0:
            src.read()
            time.sleep(0.01)
    print(f"LSL loss detected after {time.monotonic() - t0:.3f} s")
    src.close()


@child_only
def test_child_a_silent_stream_stalls(lsl):
    outlet = _outlet(lsl, "byogg_emg_e")
    src = LslEmg(LslEmgConfig(stream_name="byogg_emg_e", stall_s=0.3, resolve_timeout_s=3.0))
    src.open(time.monotonic)
    outlet.push_sample([0.0, 1.0, 2.0, 3.0])
    assert len(_read_all(src, 1)) == 1
    t0 = time.monotonic()
    with pytest.raises(DeviceNotConnectedError, match=r"got none for 0\.3"):
        while time.monotonic() - t0 < 3.0:
            src.read()
            time.sleep(0.01)
    assert time.monotonic() - t0 < 0.6
    src.close()
