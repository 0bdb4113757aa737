"""The control side against a perception node in another process, on loopback (scouting off, tcp/127.0.0.1): a
perception node that goes silent (SIGSTOP: no heartbeat, the connection open, as a dropped link) or dies
(SIGKILL) during an approach, after its grasps came, ends the approach in the safe state ``perception_lost``
(the link watchdog of :mod:`byogg.nodes.control`) within the heartbeat timeout plus one loop tick, and the
session goes on."""

from __future__ import annotations

import os
import signal
import threading
import time

import pytest

pytest.importorskip("zenoh")
pytest.importorskip("mujoco")

from test_control_node import Events, _endpoint, start_perception_node  # noqa: E402

from byogg.live.config import build_live_config  # noqa: E402
from byogg.live.events import CommandSent, ReferenceReady, SafeState, Transition  # noqa: E402
from byogg.live.session import run_session  # noqa: E402
from byogg.net.link import close_shared_links, shared_link  # noqa: E402
from byogg.net.session import NetConfig  # noqa: E402
from byogg.nodes.control import link_watchdog, remote_overrides  # noqa: E402
from byogg.types import ControllerState  # noqa: E402

HEARTBEAT_TIMEOUT_S = 0.25
TICK_S = 0.1  # the loop's longest wait in a tick (a camera read, a worker's result): min(2 / fps, 0.1 s)


class FaultAtReference(Events):
    """Keeps the events; at the first reference with grasps of attempts ``at`` (a list, consumed in order), runs
    the next of ``faults`` on the loop's thread (the approach is in progress: the grasps came)."""

    def __init__(self, faults):
        super().__init__()
        self.faults = list(faults)
        self.injected: list[tuple[float, int]] = []  # (time, attempt)

    def handle(self, event):
        super().handle(event)
        if isinstance(event, ReferenceReady) and len(event.reference.grasps) and self.faults:
            fault = self.faults.pop(0)
            fault()
            self.injected.append((time.monotonic(), event.attempt))


@pytest.mark.slow
def test_a_silent_or_dead_perception_node_mid_approach_ends_it_safe_within_the_heartbeat_timeout():
    ep = _endpoint()
    node = start_perception_node(ep)
    remote = remote_overrides({"depth": "remote", "grasps": "remote"},
                              {"connect": (ep,), "heartbeat_timeout_s": HEARTBEAT_TIMEOUT_S})
    cfg = build_live_config(camera="sim", emg="sim", hand="sim", depth="remote", grasps="remote", trials=3,
                            status=False, overrides=remote)
    link = shared_link(NetConfig(connect=(ep,)))  # the components' link (the same config: the same object)
    watchdog = link_watchdog(cfg, link)
    assert watchdog is not None and watchdog.timeout_s == HEARTBEAT_TIMEOUT_S
    procs = {"node": node}
    last_hb: dict[str, float] = {}

    def stop():
        last_hb["stop"] = link.watch.last_rx_s
        os.kill(procs["node"].pid, signal.SIGSTOP)

    def kill():
        os.kill(procs["node"].pid, signal.SIGKILL)

    events = FaultAtReference([stop, kill])
    outcome = {}
    session = threading.Thread(target=lambda: outcome.setdefault(
        "o", run_session(cfg, observers=[events], watchdogs=[watchdog])))
    try:
        session.start()
        deadline = time.monotonic() + 180.0
        while len(events.injected) < 1 and time.monotonic() < deadline:
            time.sleep(0.01)
        assert events.injected, "no approach got its grasps"
        t_stop, attempt1 = events.injected[0]
        while not events.of(SafeState) and time.monotonic() < t_stop + 5.0:
            time.sleep(0.005)
        safe = events.of(SafeState)
        assert safe and safe[0].reason == "perception_lost" and "no heartbeat" in safe[0].detail, safe
        s1 = safe[0]
        # within the heartbeat timeout plus a tick of the last heartbeat; the hand home at that instant
        assert s1.detected_s - last_hb["stop"] <= HEARTBEAT_TIMEOUT_S + TICK_S, (s1, last_hb)
        assert s1.t_s - s1.detected_s <= TICK_S
        print(f"SIGSTOP to the safe state: {1e3 * (s1.t_s - t_stop):.0f} ms")
        _assert_home_at(events, s1, attempt1)
        os.kill(node.pid, signal.SIGCONT)  # the link is back: the next approach is served

        while len(events.injected) < 2 and time.monotonic() < deadline:
            time.sleep(0.01)
        assert len(events.injected) == 2, "no approach got its grasps after the link came back"
        t_kill, attempt2 = events.injected[1]
        node.wait(5.0)
        while len(_lost(events)) < 2 and time.monotonic() < t_kill + 5.0:
            time.sleep(0.005)
        s2 = _lost(events)[1]
        print(f"SIGKILL to the safe state: {1e3 * (s2.t_s - t_kill):.0f} ms ({s2.detail})")
        assert s2.t_s - t_kill <= HEARTBEAT_TIMEOUT_S + TICK_S, s2
        _assert_home_at(events, s2, attempt2)
        assert session.is_alive()  # the session goes on

        procs["node"] = start_perception_node(ep)  # restarted: the session's last trial can finish
        session.join(300.0)
        assert not session.is_alive(), "the session did not end"
        assert outcome["o"].exit_code == 0
        assert watchdog.trips == 2
    finally:
        for p in procs.values():
            if p.poll() is None:
                os.kill(p.pid, signal.SIGCONT)
                p.kill()
                p.wait(5.0)
        close_shared_links()


def _lost(events: Events) -> list[SafeState]:
    return [s for s in events.of(SafeState) if s.reason == "perception_lost"]


def _assert_home_at(events: Events, safe: SafeState, attempt: int) -> None:
    """The approach ended at the safe state (RELEASE), the hand sent home then, and no wrist command in between."""
    with events.lock:
        evs = list(events.events)
    i = evs.index(safe)
    trs = [e for e in evs[:i] if isinstance(e, Transition)]
    assert trs and trs[-1].to_state is ControllerState.RELEASE and trs[-2].to_state is ControllerState.APPROACH
    cmds = [e for e in evs[:i] if isinstance(e, CommandSent)]
    assert cmds and cmds[-1].op == "go_home" and cmds[-1].t_s >= safe.detected_s
