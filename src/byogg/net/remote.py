"""What the ``remote`` depth estimator and grasp generator share: their link parameters and the call.

A ``remote`` component sends its stage's input to a perception node (``byogg node perception``) and returns
the node's output as its own: the pipeline does not know the work was done elsewhere. The time budget
(``timeout_s``) bounds every call: no reply in time is "no grasps" (or "no depth"), with :attr:`RemoteStage.status`
saying so; a perception node that is lost (no heartbeat for ``heartbeat_timeout_s``, or its process gone) is
:class:`~byogg.net.link.PerceptionLostError`; an error the node's component raised is
:class:`~byogg.net.link.RemoteError` (both :class:`~byogg.errors.ByoggError`: the live loop's safe state
``worker_error``, after which the session goes on and the next trigger asks again).
"""

from __future__ import annotations

import logging
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, TypeVar

from byogg.errors import require_package
from byogg.net.link import PerceptionLink, RemoteError, shared_link
from byogg.net.session import DEFAULT_PORT, NetConfig
from byogg.validate import check_positive, check_range

__all__ = ["RemoteConfig", "RemoteStage"]

logger = logging.getLogger(__name__)

R = TypeVar("R")
_STARTUP_S = 3.0  # a link this young may still be connecting: the first call waits this long for a heartbeat


@dataclass(frozen=True)
class RemoteConfig:
    """Where the perception node is and how long to wait for it.

    Attributes:
        connect: endpoints of the perception node (its ``--listen``).
        listen: endpoints this side listens on (none: it only connects; the usual setup).
        zenoh_config: a zenoh configuration file (TLS, access control); ``""`` for none.
        hand: the hand whose keys the node serves (``byogg/<hand>/perception/...``).
        timeout_s: the time budget of one request (less than the live loop's ``worker_timeout_s``).
        heartbeat_timeout_s: the perception node is lost after this long without a heartbeat.
        heartbeat_period_s: this side's heartbeat period (the perception node watches it).
    """

    connect: tuple[str, ...] = (f"tcp/127.0.0.1:{DEFAULT_PORT}",)
    listen: tuple[str, ...] = ()
    zenoh_config: str = ""
    hand: str = "hannes"
    timeout_s: float = 2.0
    heartbeat_timeout_s: float = 0.25
    heartbeat_period_s: float = 0.05

    def __post_init__(self) -> None:
        self.net  # noqa: B018  (checks the endpoints, the hand and the file)
        check_positive("remote.timeout_s", self.timeout_s)
        check_range("remote.heartbeat_period_s", self.heartbeat_period_s, 0.005, 5.0)
        check_range("remote.heartbeat_timeout_s", self.heartbeat_timeout_s, 2 * self.heartbeat_period_s, 60.0)

    @property
    def net(self) -> NetConfig:
        return NetConfig(hand=self.hand, listen=tuple(self.listen), connect=tuple(self.connect),
                         zenoh_config=self.zenoh_config)


class RemoteStage:
    """One ``remote`` component's link and bookkeeping (the link opens on the first call, shared per process).

    Attributes:
        status: the last call's outcome: ``ok``, ``timeout: ...`` or ``not called``.
        timings_ms: the node's times of the last reply, and ``round_trip`` (request out to reply decoded).
    """

    def __init__(self, cfg: RemoteConfig, service: str, link: PerceptionLink | None = None) -> None:
        require_package("zenoh", "net")
        self.cfg, self.service = cfg, service
        self._link = link
        self._lock = threading.Lock()
        self.status = "not called"
        self.timings_ms: dict[str, float] = {}
        self.component = ""

    @property
    def link(self) -> PerceptionLink:
        with self._lock:
            if self._link is None or self._link.closed:
                self._link = shared_link(self.cfg.net, heartbeat_period_s=self.cfg.heartbeat_period_s)
            return self._link

    def call(self, build: Callable[[int], bytes], decode: Callable[[bytes], R]) -> R | None:
        """``build(request_id)`` sent; the checked reply (``status == "ok"``), or None after the time budget.

        Raises:
            PerceptionLostError: no perception node alive.
            RemoteError: the node's component raised (the reply says what).
        """
        link = self.link
        rid = link.next_id()
        young = time.monotonic() - link.opened_s < _STARTUP_S
        t0 = time.perf_counter()
        reply = link.call(self.service, build(rid), request_id=rid, decode=decode, budget_s=self.cfg.timeout_s,
                          heartbeat_timeout_s=self.cfg.heartbeat_timeout_s,
                          first_wait_s=_STARTUP_S if young else self.cfg.heartbeat_timeout_s)
        if reply is None:
            self.status = f"timeout: no reply from {self.service} within {self.cfg.timeout_s} s"
            self.timings_ms = {}
            return None
        self.component = str(getattr(reply, "component", ""))
        self.timings_ms = {**reply.timings_ms, "round_trip": 1e3 * (time.perf_counter() - t0)}
        if reply.status != "ok":
            self.status = f"error: {reply.detail}"
            raise RemoteError(f"{self.service} ({self.component or 'perception node'}): {reply.detail}")
        self.status = "ok"
        return reply

    def stats(self) -> dict[str, Any]:
        """The link's counters and drops (empty before the first call)."""
        return self._link.stats() if self._link is not None else {}
