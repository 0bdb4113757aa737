"""Heartbeats between nodes: each node says it is alive, and watches the nodes it depends on.

A node publishes a :class:`~byogg.net.messages.Heartbeat` on ``byogg/<hand>/heartbeat/<node>`` every
``period_s`` from a thread of its own, and holds a zenoh liveliness token ``byogg/<hand>/alive/<node>/<name>``.
A watcher (:class:`PeerWatch`) takes the other node for lost when no heartbeat came for ``timeout_s`` (a hung
process, a cable pulled) or at once when the token of the node that sent the last heartbeat goes away (the
process died and its connection closed: zenoh says so as soon as the link drops).
"""

from __future__ import annotations

import logging
import os
import socket
import threading
import time
from collections.abc import Callable
from typing import Any

from byogg.errors import require_package
from byogg.net.keys import ALIVE, HEARTBEAT, key
from byogg.net.messages import Heartbeat
from byogg.net.session import callback
from byogg.net.wire import DropCounter, Limits, MessageError

__all__ = ["HeartbeatPublisher", "PeerWatch", "instance_name"]

logger = logging.getLogger(__name__)


def instance_name(tag: str = "") -> str:
    """A node instance's name: host, process id and an optional tag (at most 128 characters; no ``/``)."""
    name = f"{socket.gethostname()}-{os.getpid()}" + (f"-{tag}" if tag else "")
    return "".join(c if c.isalnum() or c in "-_." else "_" for c in name)[:128]


class HeartbeatPublisher:
    """Publishes ``node``'s heartbeat every ``period_s`` (a daemon thread) and declares its liveliness token.

    Args:
        session: an open zenoh session.
        hand: the key prefix's hand.
        node: the role (``perception``, ``control``, ``view``).
        period_s: the time between heartbeats.
        info: called for each heartbeat's counters (str -> number).
        name: the instance's name (default :func:`instance_name`).
    """

    def __init__(self, session: Any, hand: str, node: str, *, period_s: float = 0.05,
                 info: Callable[[], dict[str, float]] | None = None, name: str | None = None) -> None:
        self.node, self.period_s = node, float(period_s)
        self.name = name or instance_name()
        self._info = info or dict
        zenoh = require_package("zenoh", "net")
        # the highest priority, sent at once, dropped rather than queued: a heartbeat overtakes a large frame or
        # depth map on the same link (zenoh keeps a queue per priority), and a late one is worth nothing
        self._pub = session.declare_publisher(key(hand, HEARTBEAT, node), priority=zenoh.Priority.REAL_TIME,
                                              express=True, congestion_control=zenoh.CongestionControl.DROP)
        self._token = session.liveliness().declare_token(key(hand, ALIVE, node, self.name))
        self._stop = threading.Event()
        self.seq = 0
        self._thread = threading.Thread(target=self._run, name=f"byogg-heartbeat-{node}", daemon=True)
        self._thread.start()

    def _run(self) -> None:
        next_s = time.monotonic()
        while not self._stop.is_set():
            try:
                info = {k: float(v) for k, v in self._info().items()}
                self._pub.put(Heartbeat(self.node, self.name, self.seq, time.monotonic(), self.period_s, info).to_bytes())
                self.seq += 1
            except Exception:  # a closed session at shutdown; nothing the node can do about a heartbeat
                logger.debug("heartbeat %s: not sent", self.node, exc_info=True)
            next_s += self.period_s
            self._stop.wait(max(0.0, next_s - time.monotonic()))

    def close(self) -> None:
        """Stop publishing and withdraw the liveliness token."""
        self._stop.set()
        self._thread.join(1.0)
        for what in (self._token, self._pub):
            try:
                what.undeclare()
            except Exception:  # the session closed first
                logger.debug("heartbeat %s: undeclare failed", self.node, exc_info=True)


class PeerWatch:
    """Watches the heartbeats and liveliness tokens of ``node`` (the other side).

    Args:
        session: an open zenoh session.
        hand: the key prefix's hand.
        node: the role watched.
        limits: size limits of a received heartbeat; bad ones are dropped and counted in ``drops``.
        clock: the watcher's clock (receipt times).
    """

    def __init__(self, session: Any, hand: str, node: str, *, limits: Limits | None = None,
                 drops: DropCounter | None = None, clock: Callable[[], float] = time.monotonic) -> None:
        self.node, self.clock = node, clock
        self.limits = limits or Limits()
        self.drops = drops or DropCounter()
        self._lock = threading.Lock()
        self.last: Heartbeat | None = None  # the newest heartbeat
        self.last_rx_s: float | None = None  # when it came (this side's clock)
        self.gone_s: float | None = None  # when the sender of the newest heartbeat withdrew its token
        self._withdrawn: set[str] = set()  # instances whose token went (their late heartbeats are dropped)
        self.received = 0
        self._sub = session.declare_subscriber(key(hand, HEARTBEAT, node), callback(self._on_heartbeat))
        self._live = session.liveliness().declare_subscriber(key(hand, ALIVE, node, "*"), callback(self._on_token))

    def _on_heartbeat(self, sample: Any) -> None:
        try:
            hb = Heartbeat.from_bytes(sample.payload.to_bytes(), self.limits)
        except MessageError as exc:
            self.drops.count(exc.reason)
            return
        except Exception:  # noqa: BLE001  (a receiver never fails on what it is sent)
            self.drops.count("malformed")
            return
        if hb.node != self.node:
            self.drops.count("invalid")
            return
        with self._lock:
            if hb.name in self._withdrawn:  # sent before its token went, delivered after: not a sign of life
                withdrawn = True
            else:
                withdrawn = False
                self.last, self.last_rx_s = hb, float(self.clock())
                self.received += 1
        if withdrawn:
            self.drops.count("withdrawn")

    def _on_token(self, sample: Any) -> None:
        name = str(sample.key_expr).rsplit("/", 1)[-1]
        if str(sample.kind).upper().endswith("DELETE"):
            with self._lock:
                self._withdrawn.add(name)
                if self.last is not None and self.last.name == name:
                    self.gone_s = float(self.clock())
            logger.info("%s node %s: gone", self.node, name)
        else:  # the instance (re)declared its token: a reconnected node is alive again
            with self._lock:
                self._withdrawn.discard(name)

    def age_s(self, now_s: float | None = None) -> float:
        """Seconds since the newest heartbeat (inf: none yet)."""
        with self._lock:
            last = self.last_rx_s
        return float("inf") if last is None else max(0.0, (float(self.clock()) if now_s is None else now_s) - last)

    def alive(self, timeout_s: float, now_s: float | None = None) -> bool:
        """A heartbeat came within ``timeout_s`` and its sender's token has not gone since."""
        with self._lock:
            last, gone = self.last_rx_s, self.gone_s
        if last is None:
            return False
        now = float(self.clock()) if now_s is None else now_s
        return now - last <= timeout_s and not (gone is not None and gone >= last)

    def wait_alive(self, timeout_s: float, max_wait_s: float) -> bool:
        """Wait (real time, at most ``max_wait_s``) until :meth:`alive`; True when it is."""
        end = time.monotonic() + max_wait_s
        while not self.alive(timeout_s):
            if time.monotonic() >= end:
                return False
            time.sleep(0.005)
        return True

    def close(self) -> None:
        for what in (self._sub, self._live):
            try:
                what.undeclare()
            except Exception:  # the session closed first
                logger.debug("peer watch %s: undeclare failed", self.node, exc_info=True)
