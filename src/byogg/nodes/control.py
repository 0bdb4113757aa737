"""The control node: ``byogg live`` with perception on a perception node, and the session's streams on zenoh.

``byogg node control`` is ``byogg live`` (the same loop, sources, hand, options) whose depth and grasps are the
``remote`` components unless named otherwise; this module adds what a node needs around it:

* :func:`remote_overrides`: the ``--set`` overrides that give each ``remote`` component the node's endpoints,
  time budget and heartbeat timeout;
* :class:`LinkWatchdog` (:func:`link_watchdog`): the live loop's watchdog on the perception node's heartbeat, so
  that a perception node that dies or a link that drops during an approach ends it in the safe state
  ``perception_lost`` within ``heartbeat_timeout_s`` plus one loop tick of the last heartbeat (at once, plus a
  tick, when the node's process is gone and its connection closed);
* :class:`StreamPublisher`: a session observer that publishes the streams (ROS 2 messages in CDR for the camera,
  its intrinsics, its pose in F0 and the grasps; byogg's own messages for the controller's state and the
  commands), on a background thread, so the loop never waits for the network (a frame beyond the queue's bound
  is dropped and counted; states and commands never are).

The control node's heartbeat and its watch of the perception node are the shared link's
(:func:`byogg.net.link.shared_link`), opened before the session starts so the perception node is found before
the first trigger. Losing it during a request is the safe state ``worker_error`` (:mod:`byogg.net.remote`);
losing it during the rest of the approach is the link watchdog's ``perception_lost``. In GRASPING and RELEASE
nothing uses perception: the attempt finishes as planned (no motion the user did not ask for).
"""

from __future__ import annotations

import json
import logging
import queue
import threading
import time
from collections.abc import Callable
from typing import Any

import numpy as np

from byogg.components import registries
from byogg.live.config import LiveConfig
from byogg.live.events import (
    CommandSent,
    FrameProcessed,
    LiveEvent,
    ReferenceReady,
    SafeState,
    Transition,
)
from byogg.net import ros
from byogg.net.heartbeat import PeerWatch
from byogg.net.keys import CAMERA_IMAGE, CAMERA_INFO, COMMAND, GRASPS, POSE, STATE, key
from byogg.net.link import PerceptionLink
from byogg.net.messages import CommandMessage, StateMessage
from byogg.types import ControllerState, GraspSet
from byogg.validate import check_positive

__all__ = ["LinkWatchdog", "StreamPublisher", "link_watchdog", "remote_overrides"]

logger = logging.getLogger(__name__)


def remote_overrides(stages: dict[str, str], values: dict[str, Any]) -> list[str]:
    """``--set`` overrides (``pipeline.<stage>.params.<key>=<TOML value>``) giving each stage named ``remote`` the
    node's ``values`` (keys of :class:`byogg.net.remote.RemoteConfig`: ``connect``, ``listen``, ``hand``,
    ``zenoh_config``, ``timeout_s``, ``heartbeat_timeout_s``; ``image_encoding`` for the depth only)."""
    out = []
    for stage, name in stages.items():
        if name != "remote":
            continue
        for k, v in values.items():
            if k == "image_encoding" and stage != "depth":
                continue
            out.append(f"pipeline.{stage}.params.{k}={json.dumps(list(v) if isinstance(v, tuple) else v)}")
    return out


class LinkWatchdog:
    """The live loop's watchdog on a perception node (a :class:`byogg.live.safety.LoopWatchdog`), in APPROACH.

    It trips once per loss: when no heartbeat came for ``heartbeat_timeout_s`` (a hung node, a dropped link) or
    the sender of the newest one withdrew its liveliness token (its process died); it re-arms when heartbeats
    come again. A node never heard from trips it only after ``startup_s`` (a link that is still connecting).

    Args:
        watch: the link's watch of the perception node (:attr:`byogg.net.link.PerceptionLink.watch`).
        heartbeat_timeout_s: the node is lost after this long without a heartbeat (the remote stages' own).
        startup_s: how long a node never heard from may take to appear.
        clock: the watch's clock (heartbeat receipt times); the loop's ``now_s`` is not used, so the watch and
            the loop may run on different clocks.
    """

    reason = "perception_lost"
    states = frozenset({ControllerState.APPROACH})

    def __init__(self, watch: PeerWatch, heartbeat_timeout_s: float, *, startup_s: float = 3.0,
                 clock: Callable[[], float] = time.monotonic) -> None:
        check_positive("heartbeat_timeout_s", heartbeat_timeout_s)
        self.watch, self.timeout_s, self.startup_s, self.clock = watch, float(heartbeat_timeout_s), startup_s, clock
        self.opened_s = float(clock())
        self.lost = False
        self.trips = 0

    def check(self, now_s: float) -> str | None:
        """Why the approach must end (once per loss), or None while the node is alive."""
        now = float(self.clock())
        if self.watch.alive(self.timeout_s, now):
            self.lost = False
            return None
        if self.lost or (self.watch.last_rx_s is None and now - self.opened_s < self.startup_s):
            return None
        self.lost = True
        self.trips += 1
        w = self.watch
        if w.last_rx_s is None:
            return f"no perception node heard from in {now - self.opened_s:.3f} s"
        name = w.last.name if w.last is not None else "?"
        if w.gone_s is not None and w.gone_s >= w.last_rx_s:
            return (f"perception node {name}: gone (its liveliness token withdrew {now - w.gone_s:.3f} s ago; "
                    f"last heartbeat {now - w.last_rx_s:.3f} s ago)")
        return (f"perception node {name}: no heartbeat for {now - w.last_rx_s:.3f} s "
                f"(heartbeat_timeout_s = {self.timeout_s:g})")


def link_watchdog(cfg: LiveConfig, link: PerceptionLink) -> LinkWatchdog | None:
    """The link watchdog of a control node's session: on ``link`` (the remote stages' shared link), with the
    heartbeat timeout of the first ``remote`` stage (depth, then grasps); None when no stage is remote."""
    regs = registries()
    p = cfg.run.pipeline
    for stage, spec in (("depth", p.depth), ("grasps", p.grasps)):
        if spec.name == "remote":
            timeout_s = regs[stage].make_config("remote", spec.params).heartbeat_timeout_s
            return LinkWatchdog(link.watch, timeout_s)
    return None


_STOP = object()


class StreamPublisher:
    """Publishes a session's streams under ``byogg/<hand>/`` (a :class:`~byogg.live.events.SessionObserver`).

    Args:
        session: an open zenoh session.
        hand: the key prefix's hand.
        image_hz: the most camera images (and intrinsics) a second; poses go with every tracked frame.
        max_pending: frames waiting for the publishing thread beyond which new ones are dropped (counted).
        wall_offset_s: added to session times for the ROS stamps (default: wall clock minus the monotonic clock).
    """

    def __init__(self, session: Any, hand: str, *, image_hz: float = 10.0, max_pending: int = 8,
                 wall_offset_s: float | None = None) -> None:
        self.hand = hand
        self._pubs = {k: session.declare_publisher(key(hand, k))
                      for k in (CAMERA_IMAGE, CAMERA_INFO, POSE, GRASPS, STATE, COMMAND)}
        self.image_period_s = 1.0 / image_hz if image_hz > 0 else float("inf")
        self.max_pending = int(max_pending)
        self.offset_s = time.time() - time.monotonic() if wall_offset_s is None else float(wall_offset_s)
        self.cam_id, self.world_id = ros.camera_frame_id(hand), ros.world_frame_id(hand)
        self.dropped = 0
        self.published: dict[str, int] = {k: 0 for k in self._pubs}
        self._q: queue.Queue[Any] = queue.Queue()
        self._frames_waiting = 0
        self._lock = threading.Lock()
        self._last_image_s = -np.inf
        self._state = ControllerState.IDLE
        self._attempt: int | None = None
        self._grasps: GraspSet | None = None
        self._candidate: int | None = None
        self._thread = threading.Thread(target=self._run, name="byogg-stream-publisher", daemon=True)
        self._thread.start()

    # -- the loop's thread: decide what goes, hand it over -------------------------------------------------
    def handle(self, event: LiveEvent) -> None:
        if isinstance(event, FrameProcessed):
            self._frame(event)
        elif isinstance(event, Transition):
            self._state = event.to_state
            if event.to_state is ControllerState.IDLE:
                self._attempt = None
            self._put(("state", StateMessage(event.t_s, event.to_state.value, self._attempt, event.event)))
        elif isinstance(event, SafeState):
            self._put(("state", StateMessage(event.t_s, self._state.value, self._attempt, event.reason,
                                             event.detail)))
        elif isinstance(event, CommandSent):
            c = event.command
            fingers = event.fingers_cmd if c is None else c.fingers_cmd
            self._put(("command", CommandMessage(event.t_s, event.op, None if c is None else c.wps_cmd,
                                                 None if c is None else c.wfe_cmd, fingers)))
        elif isinstance(event, ReferenceReady):
            self._attempt, self._grasps, self._candidate = event.attempt, event.reference.grasps, None
            self._put(("grasps", (event.reference.grasps, event.t_s, None)))

    def _frame(self, ev: FrameProcessed) -> None:
        if ev.attempt is not None:
            self._attempt = ev.attempt
        if ev.T_world_cam is not None and ev.tracking_ok:
            self._put(("pose", (np.array(ev.T_world_cam), ev.frame.timestamp_s)))
        if ev.candidate != self._candidate and self._grasps is not None and ev.attempt is not None:
            self._candidate = ev.candidate
            self._put(("grasps", (self._grasps, ev.frame.timestamp_s, ev.candidate)))
        if ev.frame.timestamp_s - self._last_image_s < self.image_period_s:
            return
        with self._lock:
            if self._frames_waiting >= self.max_pending:
                self.dropped += 1
                return
            self._frames_waiting += 1
        self._last_image_s = ev.frame.timestamp_s
        self._put(("image", ev.frame))

    def _put(self, item: Any) -> None:
        self._q.put(item)

    # -- the publishing thread -----------------------------------------------------------------------------
    def _run(self) -> None:
        while True:
            item = self._q.get()
            if item is _STOP:
                return
            what, value = item
            try:
                self._publish(what, value)
            except Exception:  # noqa: BLE001  (a stream that fails must not stop the others, nor the loop)
                logger.warning("stream %s: not published", what, exc_info=True)
            finally:
                if what == "image":
                    with self._lock:
                        self._frames_waiting -= 1

    def _publish(self, what: str, value: Any) -> None:
        if what == "image":
            f = value
            stamp = f.timestamp_s + self.offset_s
            self._send(CAMERA_IMAGE, ros.serialize(ros.image_msg(f.image_rgb_u8, stamp, self.cam_id)))
            self._send(CAMERA_INFO, ros.serialize(ros.camera_info_msg(f.intrinsics, stamp, self.cam_id)))
        elif what == "pose":
            T, t = value
            self._send(POSE, ros.serialize(ros.pose_stamped_msg(T, t + self.offset_s, self.world_id)))
        elif what == "grasps":
            g, t, selected = value
            self._send(GRASPS, ros.serialize(ros.grasp_markers_msg(g, t + self.offset_s, self.world_id,
                                                                   selected=selected)))
        else:
            self._send(STATE if what == "state" else COMMAND, value.to_bytes())

    def _send(self, k: str, data: bytes) -> None:
        self._pubs[k].put(data)
        self.published[k] += 1

    def close(self) -> None:
        """Publish what is queued, then stop."""
        self._q.put(_STOP)
        self._thread.join(5.0)
        for p in self._pubs.values():
            try:
                p.undeclare()
            except Exception:  # noqa: BLE001  (the session closed first)
                logger.debug("stream publisher: undeclare failed", exc_info=True)

