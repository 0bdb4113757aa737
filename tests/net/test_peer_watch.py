"""PeerWatch on hand-made samples (no zenoh): a heartbeat delivered after its sender's token went is no sign
of life, and a node that declares its token again is alive with its next heartbeat."""

from __future__ import annotations

from types import SimpleNamespace

from byogg.net.heartbeat import PeerWatch
from byogg.net.messages import Heartbeat


class _Session:
    """The two declarations PeerWatch makes (the test calls its handlers itself)."""

    def declare_subscriber(self, key, handler):
        return SimpleNamespace(undeclare=lambda: None)

    def liveliness(self):
        return SimpleNamespace(declare_subscriber=self.declare_subscriber)


def _heartbeat(name, seq):
    data = Heartbeat(node="perception", name=name, seq=seq, t_s=float(seq), period_s=0.05).to_bytes()
    return SimpleNamespace(payload=SimpleNamespace(to_bytes=lambda: data))


def _token(name, kind):
    return SimpleNamespace(key_expr=f"byogg/h/alive/perception/{name}", kind=kind)


def test_a_late_heartbeat_of_a_withdrawn_node_does_not_revive_it():
    now = [0.0]
    watch = PeerWatch(_Session(), "h", "perception", clock=lambda: now[0])
    watch._on_heartbeat(_heartbeat("box-1", 0))
    assert watch.alive(0.25)
    now[0] = 0.1
    watch._on_token(_token("box-1", "SampleKind.DELETE"))
    assert not watch.alive(0.25)
    now[0] = 0.11  # queued before the token went, delivered after
    watch._on_heartbeat(_heartbeat("box-1", 1))
    assert not watch.alive(0.25)
    assert watch.drops.snapshot().get("withdrawn") == 1
    # a restarted node (another instance) is alive with its first heartbeat
    watch._on_heartbeat(_heartbeat("box-2", 0))
    assert watch.alive(0.25)


def test_a_reconnected_instance_is_alive_again_after_its_token_returns():
    now = [0.0]
    watch = PeerWatch(_Session(), "h", "perception", clock=lambda: now[0])
    watch._on_heartbeat(_heartbeat("box-1", 0))
    watch._on_token(_token("box-1", "SampleKind.DELETE"))
    watch._on_token(_token("box-1", "SampleKind.PUT"))
    now[0] = 0.2
    watch._on_heartbeat(_heartbeat("box-1", 5))
    assert watch.alive(0.25)
