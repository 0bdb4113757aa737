"""The control side against a perception node in another process: ``kill -9`` of the node during a request puts
the hand in the safe state within the heartbeat timeout, the session goes on, and after the node is restarted
the next attempt gets its grasps from it."""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
import threading
import time

import pytest

pytest.importorskip("zenoh")
pytest.importorskip("mujoco")

from byogg.live.config import build_live_config  # noqa: E402
from byogg.live.events import AttemptEnded, SafeState  # noqa: E402
from byogg.live.session import run_session  # noqa: E402
from byogg.net.link import close_shared_links, shared_link  # noqa: E402
from byogg.net.session import NetConfig  # noqa: E402
from byogg.nodes.control import remote_overrides  # noqa: E402

HEARTBEAT_TIMEOUT_S = 0.25


def _endpoint() -> str:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return f"tcp/127.0.0.1:{s.getsockname()[1]}"


def start_perception_node(endpoint: str, *args: str, timeout_s: float = 120.0) -> subprocess.Popen:
    """``byogg node perception --listen endpoint`` in a subprocess, returned once it prints its ready line."""
    p = subprocess.Popen([sys.executable, "-m", "byogg.cli.main", "node", "perception", "--listen", endpoint, *args],
                         stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True)
    got: list[str] = []
    reader = threading.Thread(target=lambda: got.append(p.stdout.readline()), daemon=True)
    reader.start()
    reader.join(timeout_s)
    if not got or "perception node ready" not in got[0]:
        p.kill()
        raise AssertionError(f"the perception node did not start: {got}")
    return p


class Events:
    """A session observer keeping the events with the time they came (the session clock is time.monotonic)."""

    def __init__(self):
        self.events = []
        self.lock = threading.Lock()

    def handle(self, event):
        with self.lock:
            self.events.append(event)

    def close(self):
        pass

    def of(self, kind):
        with self.lock:
            return [e for e in self.events if isinstance(e, kind)]


@pytest.mark.slow
def test_kill_9_of_the_perception_node_during_a_request_is_the_safe_state_and_a_restart_serves_again():
    ep = _endpoint()
    node = start_perception_node(ep)
    remote = remote_overrides({"depth": "remote", "grasps": "remote"},
                              {"connect": (ep,), "heartbeat_timeout_s": HEARTBEAT_TIMEOUT_S})
    # two trials: the user's further attempts at the first may come before the node is back (each one then ends
    # in the same safe state at once); the second trial starts after it
    cfg = build_live_config(camera="sim", emg="sim", hand="sim", depth="remote", grasps="remote", trials=2,
                            status=False, overrides=remote)
    link = shared_link(NetConfig(connect=(ep,)))  # the components' link (the same config: the same object)
    events = Events()
    outcome = {}
    session = threading.Thread(target=lambda: outcome.setdefault("o", run_session(cfg, observers=[events])))
    killed: dict[str, float] = {}
    try:
        session.start()
        # the first attempt: D0 came back, the grasps are being computed (antipodal on 20000 points: >100 ms)
        deadline = time.monotonic() + 120.0
        while time.monotonic() < deadline:
            c = link.counters
            if c["requests"] >= 2 and c["requests"] - c["replies"] - c["timeouts"] - c["lost"] == 1:
                os.kill(node.pid, signal.SIGKILL)
                killed["t"] = time.monotonic()
                break
            time.sleep(0.0005)
        assert killed, f"no request in flight to kill the node during: {dict(link.counters)}"
        node.wait(5.0)
        while not events.of(SafeState) and time.monotonic() < killed["t"] + 5.0:
            time.sleep(0.005)
        safe = events.of(SafeState)
        assert safe and safe[0].reason == "worker_error" and "no perception node alive" in safe[0].detail, safe
        reaction_s = safe[0].t_s - killed["t"]
        print(f"kill -9 to the hand home: {1e3 * reaction_s:.0f} ms")
        assert 0.0 < reaction_s <= 0.3, reaction_s
        assert link.counters["lost"] >= 1 and session.is_alive()  # the session goes on

        node = start_perception_node(ep)  # restarted: the next attempt is served
        restarted = len(events.of(AttemptEnded))
        session.join(300.0)
        assert not session.is_alive(), "the session did not end"
        ended = events.of(AttemptEnded)
        assert ended[0].result.status == "aborted"
        after = [a for a in ended[restarted:] if a.result.status != "aborted"]
        assert after and len(after[0].result.reference.grasps) > 0, "no attempt after the restart got grasps"
        assert {s.reason for s in events.of(SafeState)} == {"worker_error", "stopped"}
        assert outcome["o"].exit_code == 0
    finally:
        node.kill()
        node.wait(5.0)
        close_shared_links()
