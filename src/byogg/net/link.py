"""The control side's link to a perception node: one zenoh session, heartbeats both ways, requests on a budget.

:meth:`PerceptionLink.call` sends one request to a perception node's queryable and waits for its reply, at most
``budget_s``; it never blocks longer (the reply is a callback of zenoh's, the wait is an event's):

* a valid reply in time is returned;
* no reply in time returns None (the caller says "no grasps" or "no depth"; counted under ``timeouts``); a reply
  that comes later is discarded (``late``);
* a perception node that is lost before or during the wait (no heartbeat for ``heartbeat_timeout_s``, or its
  liveliness token gone: the process died) raises :class:`PerceptionLostError` at once (``lost``);
* a reply that fails its checks is dropped and counted under its reason (:attr:`PerceptionLink.drops`), and the
  wait goes on (another node may answer, or the budget ends it).

Links are shared: :func:`shared_link` gives every ``remote`` component of a process with the same
:class:`~byogg.net.session.NetConfig` one session and one heartbeat (closed at exit).
"""

from __future__ import annotations

import atexit
import itertools
import logging
import threading
import time
from collections import Counter
from collections.abc import Callable
from typing import Any, TypeVar

from byogg.errors import ByoggError, require_package
from byogg.net.heartbeat import HeartbeatPublisher, PeerWatch, instance_name
from byogg.net.keys import key
from byogg.net.session import NetConfig, callback, open_session
from byogg.net.wire import DropCounter, Limits, MessageError

__all__ = ["PerceptionLink", "PerceptionLostError", "RemoteError", "close_shared_links", "shared_link"]

logger = logging.getLogger(__name__)

R = TypeVar("R")
_POLL_S = 0.005  # how often a waiting call looks at the perception node's heartbeat
_LATE_GRACE_S = 5.0  # a query stays open this long after its budget, so that a late reply is seen and counted


class PerceptionLostError(ByoggError):
    """No perception node is alive (no heartbeat, or it died) before or during a request."""


class RemoteError(ByoggError):
    """The perception node answered with an error (its component raised)."""


class _Pending:
    """One request in flight: its id, its deadline, the reply when it comes."""

    def __init__(self, request_id: int, deadline_s: float) -> None:
        self.request_id, self.deadline_s = request_id, deadline_s
        self.event = threading.Event()
        self.lock = threading.Lock()
        self.result: Any = None
        self.closed = False  # the caller stopped waiting (timeout or lost): later replies are late

    def close(self) -> bool:
        """Stop waiting; True when the reply had come all the same."""
        with self.lock:
            self.closed = True
            return self.event.is_set()


class PerceptionLink:
    """One session to perception nodes (see the module's docstring).

    Args:
        net: endpoints and the hand (keys under ``byogg/<hand>/``).
        heartbeat_period_s: this side's heartbeat period (``heartbeat/control``).
        limits: size limits of what is received.
        session: an open zenoh session to use (default: one opened for ``net``; closed by :meth:`close`).
    """

    def __init__(self, net: NetConfig, *, heartbeat_period_s: float = 0.05, limits: Limits | None = None,
                 session: Any = None) -> None:
        self.net = net
        self.limits = limits or Limits()
        self._own_session = session is None
        self.session = open_session(net, self.limits) if session is None else session
        self.drops = DropCounter()
        self._lock = threading.Lock()
        self.counters: Counter[str] = Counter()
        self._ids = itertools.count(1)
        self.watch = PeerWatch(self.session, net.hand, "perception", limits=self.limits, drops=self.drops)
        self.heartbeat = HeartbeatPublisher(self.session, net.hand, "control", period_s=heartbeat_period_s,
                                            info=self._info, name=instance_name("control"))
        self.closed = False
        self.opened_s = time.monotonic()
        self._zenoh = require_package("zenoh", "net")

    def _info(self) -> dict[str, float]:
        with self._lock:
            return {k: float(v) for k, v in self.counters.items()}

    def _count(self, what: str) -> None:
        with self._lock:
            self.counters[what] += 1

    def stats(self) -> dict[str, Any]:
        """The counters (``requests``, ``replies``, ``timeouts``, ``late``, ``lost``, ``errors``) and the drops."""
        return {**self._info(), "dropped": self.drops.snapshot()}

    def next_id(self) -> int:
        return next(self._ids)

    def _lost(self, what: str, heartbeat_timeout_s: float) -> PerceptionLostError:
        self._count("lost")
        age = self.watch.age_s()
        seen = "never" if age == float("inf") else f"{age:.3f} s ago"
        return PerceptionLostError(f"{what}: no perception node alive on {key(self.net.hand, 'heartbeat/perception')} "
                                   f"(last heartbeat {seen}, heartbeat_timeout_s = {heartbeat_timeout_s}; "
                                   f"connect {list(self.net.connect) or '-'}, listen {list(self.net.listen) or '-'})")

    def call(self, service: str, payload: bytes, *, request_id: int, decode: Callable[[bytes], R],
             budget_s: float, heartbeat_timeout_s: float, first_wait_s: float | None = None) -> R | None:
        """Send ``payload`` to the queryable ``byogg/<hand>/<service>``; the decoded reply, or None after ``budget_s``.

        Args:
            service: the service key under the hand (``perception/grasps``).
            payload: the request's bytes.
            request_id: the request's id; a reply must carry it (``decode(bytes).request_id``).
            decode: the reply's checked decoding (:class:`MessageError` on a bad one).
            budget_s: the longest wait for the reply.
            heartbeat_timeout_s: a perception node without a heartbeat for this long is lost.
            first_wait_s: how long to wait for a heartbeat when none is recent (default ``heartbeat_timeout_s``;
                longer for a link that is still connecting).

        Raises:
            PerceptionLostError: no perception node alive before or during the wait.
        """
        if self.closed:
            raise PerceptionLostError(f"{service}: the link is closed")
        # a node that was just (re)started or connected: its first heartbeat may still be on the way
        wait = heartbeat_timeout_s if first_wait_s is None else first_wait_s
        if not self.watch.alive(heartbeat_timeout_s) and not self.watch.wait_alive(heartbeat_timeout_s, wait):
            raise self._lost(service, heartbeat_timeout_s)
        start = time.monotonic()
        pending = _Pending(request_id, start + budget_s)
        self._count("requests")
        self.session.get(key(self.net.hand, service), callback(lambda reply: self._on_reply(pending, reply, decode)),
                         payload=payload, timeout=budget_s + _LATE_GRACE_S,
                         consolidation=self._zenoh.ConsolidationMode.NONE)  # every reply seen (and checked)
        while not pending.event.wait(_POLL_S):
            now = time.monotonic()
            if not self.watch.alive(heartbeat_timeout_s, now):
                if pending.close():
                    break
                raise self._lost(service, heartbeat_timeout_s)
            if now >= pending.deadline_s:
                if pending.close():  # it came in the last instant
                    break
                self._count("timeouts")
                logger.warning("%s: no reply within %.3f s (the time budget): request %d given up", service,
                               budget_s, request_id)
                return None
        self._count("replies")
        return pending.result

    def _on_reply(self, pending: _Pending, reply: Any, decode: Callable[[bytes], Any]) -> None:
        """A reply (zenoh's thread): checked, matched to its request, late ones discarded. Never raises."""
        try:
            sample = reply.ok
            if sample is None:
                self.drops.count("error_reply")
                return
            msg = decode(sample.payload.to_bytes())
        except MessageError as exc:
            self.drops.count(exc.reason)
            logger.debug("reply dropped: %s", exc)
            return
        except Exception:  # noqa: BLE001  (whatever a peer sends, the receiver goes on)
            self.drops.count("malformed")
            logger.debug("reply dropped", exc_info=True)
            return
        if getattr(msg, "request_id", None) != pending.request_id:
            self.drops.count("mismatched")
            return
        with pending.lock:
            late = pending.closed or pending.event.is_set()
            if not late:
                pending.result = msg
                pending.event.set()
        if late:
            self._count("late")
            logger.info("reply to request %d discarded: it came after its time budget", pending.request_id)

    def close(self) -> None:
        """Stop the heartbeat, the watch, and the session if this link opened it."""
        if self.closed:
            return
        self.closed = True
        self.heartbeat.close()
        self.watch.close()
        if self._own_session:
            try:
                self.session.close()
            except Exception:  # noqa: BLE001  (closing at exit)
                logger.debug("link: session close failed", exc_info=True)


_SHARED: dict[tuple[NetConfig, float], PerceptionLink] = {}
_SHARED_LOCK = threading.Lock()


def shared_link(net: NetConfig, *, heartbeat_period_s: float = 0.05) -> PerceptionLink:
    """The process's link for ``net`` (opened on first use, closed at exit or by :func:`close_shared_links`)."""
    with _SHARED_LOCK:
        k = (net, float(heartbeat_period_s))
        link = _SHARED.get(k)
        if link is None or link.closed:
            link = _SHARED[k] = PerceptionLink(net, heartbeat_period_s=heartbeat_period_s)
        return link


def close_shared_links() -> None:
    """Close every shared link (at exit; tests call it between cases)."""
    with _SHARED_LOCK:
        links = list(_SHARED.values())
        _SHARED.clear()
    for link in links:
        link.close()


atexit.register(close_shared_links)
