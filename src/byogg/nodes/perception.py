"""The perception node: D0 and grasps for control nodes, from any registered depth estimator and grasp generator.

``byogg node perception`` serves two zenoh queryables under ``byogg/<hand>/``:

* ``perception/depth``: a :class:`~byogg.net.messages.DepthRequest` (frame, intrinsics, sensor depth) -> a
  :class:`~byogg.net.messages.DepthReply` (D0) from its depth estimator;
* ``perception/grasps``: a :class:`~byogg.net.messages.GraspRequest` (cloud, random generator state) -> a
  :class:`~byogg.net.messages.GraspReply` from its grasp generator (plug-ins included: any registered name).

Requests are handled one at a time on one thread (a GPU model is used from one thread), in the order they
came; at most ``max_queue`` wait, more are dropped (``busy``). A request that fails its checks is dropped and
counted (no reply: the caller's time budget ends its wait); a component that raises is an ``error`` reply
naming the error, and the node goes on. The node publishes its heartbeat (``heartbeat/perception``, with its
counters) and watches the control nodes' (``heartbeat/control``; a silent one is logged).
"""

from __future__ import annotations

import logging
import queue
import threading
import time
from collections import Counter
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

from byogg.components import registries
from byogg.errors import ByoggError, ConfigError
from byogg.net.heartbeat import HeartbeatPublisher, PeerWatch, instance_name
from byogg.net.keys import PERCEPTION_DEPTH, PERCEPTION_GRASPS, key
from byogg.net.messages import DepthReply, DepthRequest, GraspReply, GraspRequest, rng_from_state, rng_state
from byogg.net.session import NetConfig, callback, open_session
from byogg.net.wire import DropCounter, Limits, MessageError
from byogg.pipeline import StageSpec
from byogg.types import DepthMap, GraspSet

__all__ = ["PerceptionServer", "PerceptionSettings", "build_components", "run_perception_node"]

logger = logging.getLogger(__name__)


@dataclass(frozen=True)
class PerceptionSettings:
    """A perception node: its endpoints, the components it serves (None: that service is not offered).

    Attributes:
        net: endpoints, hand, zenoh configuration file.
        depth: the depth estimator served on ``perception/depth``.
        grasps: the grasp generator served on ``perception/grasps``.
        heartbeat_period_s: this node's heartbeat period.
        control_timeout_s: a control node without a heartbeat for this long is logged as lost.
        max_queue: requests that may wait; more are dropped (``busy``).
        limits: size limits of the requests.
    """

    net: NetConfig
    depth: StageSpec | None = StageSpec("sensor")
    grasps: StageSpec | None = StageSpec("antipodal")
    heartbeat_period_s: float = 0.05
    control_timeout_s: float = 1.0
    max_queue: int = 4
    limits: Limits = field(default_factory=Limits)


def build_components(depth: StageSpec | None, grasps: StageSpec | None) -> tuple[Any, Any]:
    """The depth estimator and grasp generator of the specs (from the registries; plug-ins included).

    Raises:
        ConfigError: a ``remote`` component (a node serves its own), or neither given.
        UnknownComponentError, MissingDependencyError, WeightsError: as the registries raise them.
    """
    if depth is None and grasps is None:
        raise ConfigError("perception node: expected a depth estimator or a grasp generator to serve, got neither")
    regs = registries()
    out = []
    for stage, spec in (("depth", depth), ("grasps", grasps)):
        if spec is not None and spec.name == "remote":
            raise ConfigError(f"perception node: --{stage} remote: a node serves its own components, not another "
                              "node's; name a registered one (byogg list " + stage + ")")
        out.append(None if spec is None else regs[stage].create(spec.name, **dict(spec.params)))
    return out[0], out[1]


class PerceptionServer:
    """The queryables, the request thread and the heartbeats of one perception node on ``session``.

    Args:
        session: an open zenoh session.
        hand: the key prefix's hand.
        depth: the depth estimator (None: ``perception/depth`` is not served).
        grasps: the grasp generator (None: ``perception/grasps`` is not served).
        names: the components' names (in the replies).
        settings: the heartbeat period, the queue bound, the limits.
        wrap: a test's hook around each reply (e.g. a delay); default none.
    """

    def __init__(self, session: Any, hand: str, *, depth: Any = None, grasps: Any = None,
                 names: dict[str, str] | None = None, settings: PerceptionSettings | None = None,
                 wrap: Callable[[str, bytes], bytes | None] | None = None) -> None:
        s = settings or PerceptionSettings(NetConfig(hand=hand))
        self.settings, self.hand = s, hand
        self.depth, self.grasps = depth, grasps
        self.names = dict(names or {})
        self.drops = DropCounter()
        self.counters: Counter[str] = Counter()
        self._lock = threading.Lock()
        self._wrap = wrap
        self._queue: queue.Queue[Any] = queue.Queue(maxsize=s.max_queue)
        self._stop = threading.Event()
        self._queryables = []
        if depth is not None:
            self._queryables.append(session.declare_queryable(
                key(hand, PERCEPTION_DEPTH), callback(lambda q: self._enqueue("depth", q))))
        if grasps is not None:
            self._queryables.append(session.declare_queryable(
                key(hand, PERCEPTION_GRASPS), callback(lambda q: self._enqueue("grasps", q))))
        self._thread = threading.Thread(target=self._run, name="byogg-perception-node", daemon=True)
        self._thread.start()
        self.controls = PeerWatch(session, hand, "control", limits=s.limits, drops=self.drops)
        self.heartbeat = HeartbeatPublisher(session, hand, "perception", period_s=s.heartbeat_period_s,
                                            info=self.info, name=instance_name("perception"))

    # -- bookkeeping -----------------------------------------------------------------------------------------
    def _count(self, what: str) -> None:
        with self._lock:
            self.counters[what] += 1

    def info(self) -> dict[str, float]:
        """The counters a heartbeat carries: requests served, errors, drops, the queue."""
        with self._lock:
            out = {k: float(v) for k, v in self.counters.items()}
        out["dropped"] = float(self.drops.total)
        out["queued"] = float(self._queue.qsize())
        return out

    # -- requests --------------------------------------------------------------------------------------------
    def _enqueue(self, service: str, query: Any) -> None:
        """zenoh's thread: the query waits for the request thread (never blocks; a full queue drops it)."""
        try:
            self._queue.put_nowait((service, query, time.perf_counter()))
        except queue.Full:
            self.drops.count("busy")

    def _run(self) -> None:
        while not self._stop.is_set():
            try:
                service, query, t_in = self._queue.get(timeout=0.1)
            except queue.Empty:
                continue
            try:
                payload = query.payload.to_bytes() if query.payload is not None else b""
                reply = self.handle(service, payload, queued_ms=1e3 * (time.perf_counter() - t_in))
                if reply is not None and self._wrap is not None:
                    reply = self._wrap(service, reply)
                if reply is not None:
                    query.reply(query.key_expr, reply)
            except Exception:  # noqa: BLE001  (a failed reply must not end the node)
                logger.exception("perception node: the %s reply could not be sent", service)
            finally:
                del query  # the query ends (no reply: the caller's budget ends its wait)

    def handle(self, service: str, payload: bytes, *, queued_ms: float = 0.0) -> bytes | None:
        """The reply's bytes to ``payload`` (None: the request was dropped and counted)."""
        t0 = time.perf_counter()
        try:
            req = (DepthRequest if service == "depth" else GraspRequest).from_bytes(payload, self.settings.limits)
        except MessageError as exc:
            self.drops.count(exc.reason)
            logger.warning("perception node: a %s request dropped: %s", service, exc)
            return None
        except Exception:  # noqa: BLE001  (whatever a peer sends, the node goes on)
            self.drops.count("malformed")
            logger.warning("perception node: a %s request dropped", service, exc_info=True)
            return None
        t1 = time.perf_counter()
        try:
            out, extra = self._compute(service, req)
            status, detail = "ok", ""
        except Exception as exc:  # noqa: BLE001  (the component's failure is the reply's error; the node goes on)
            out, extra, status, detail = None, {}, "error", f"{type(exc).__name__}: {exc}"
            self._count("errors")
            (logger.warning if isinstance(exc, ByoggError) else logger.exception)(
                "perception node: %s request %d failed: %s", service, req.request_id, detail)
        t2 = time.perf_counter()
        timings = {"queued": queued_ms, "decode": 1e3 * (t1 - t0), "compute": 1e3 * (t2 - t1)}
        if service == "depth":
            msg: Any = DepthReply(req.request_id, status, out, detail, self.names.get("depth", ""), timings,
                                  encoding=req.depth_encoding)
        else:
            msg = GraspReply(req.request_id, status, out, extra.get("rng"), detail, self.names.get("grasps", ""),
                             timings)
        data = msg.to_bytes()
        self._count(f"served_{service}")
        return data

    def _compute(self, service: str, req: Any) -> tuple[Any, dict[str, Any]]:
        if service == "depth":
            d = self.depth.predict(req.frame)
            if not isinstance(d, DepthMap) or d.intrinsics != req.frame.intrinsics:
                raise TypeError(f"the depth estimator returned {type(d).__name__}, not a DepthMap of the frame")
            return d, {}
        rng = rng_from_state(req.rng)
        g = self.grasps.generate(req.cloud, rng=rng)
        if not isinstance(g, GraspSet):
            raise TypeError(f"the grasp generator returned {type(g).__name__}, not a GraspSet")
        return g, {"rng": rng_state(rng)}

    def close(self) -> None:
        """Withdraw the heartbeat and the queryables; end the request thread."""
        self.heartbeat.close()
        self.controls.close()
        for q in self._queryables:
            try:
                q.undeclare()
            except Exception:  # noqa: BLE001  (the session closed first)
                logger.debug("perception node: undeclare failed", exc_info=True)
        self._stop.set()
        self._thread.join(2.0)


def run_perception_node(settings: PerceptionSettings, *, stop: threading.Event,
                        ready: Callable[[PerceptionServer], None] | None = None,
                        status_every_s: float = 0.0) -> dict[str, Any]:
    """Build the components, open the session, serve until ``stop`` is set; returns the final counters.

    Args:
        settings: the node.
        stop: set it to end the node (a signal handler does).
        ready: called once serving (``byogg node perception`` prints its ready line).
        status_every_s: log the counters this often (0: never).

    Raises:
        ConfigError, UnknownComponentError, MissingDependencyError, WeightsError: before the session opens.
    """
    depth, grasps = build_components(settings.depth, settings.grasps)
    names = {k: spec.name for k, spec in (("depth", settings.depth), ("grasps", settings.grasps)) if spec is not None}
    session = open_session(settings.net, settings.limits)
    server = None
    try:
        server = PerceptionServer(session, settings.net.hand, depth=depth, grasps=grasps, names=names,
                                  settings=settings)
        if ready is not None:
            ready(server)
        controls_alive = False
        next_status = time.monotonic() + status_every_s
        while not stop.wait(0.1):
            alive = server.controls.alive(settings.control_timeout_s)
            if alive != controls_alive:
                (logger.info if alive else logger.warning)(
                    "perception node: %s", "a control node is connected" if alive else "no control node heard from "
                    f"for {settings.control_timeout_s} s")
                controls_alive = alive
            if status_every_s > 0 and time.monotonic() >= next_status:
                next_status += status_every_s
                logger.info("perception node: %s", server.info())
        return {**server.info(), "dropped_by_reason": server.drops.snapshot()}
    finally:
        if server is not None:
            server.close()
        session.close()
