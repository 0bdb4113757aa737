"""The control node: ``byogg live`` with perception on a perception node, and the session's streams on zenoh.

``byogg node control`` is ``byogg live`` (the same loop, sources, hand, options) whose depth and grasps are the
``remote`` components unless named otherwise; this module adds what a node needs around it:

* :func:`remote_overrides`: the ``--set`` overrides that give each ``remote`` component the node's endpoints,
  time budget and heartbeat timeout;
* :class:`StreamPublisher`: a session observer that publishes the streams (ROS 2 messages in CDR for the camera,
  its intrinsics, its pose in F0 and the grasps; byogg's own messages for the controller's state and the
  commands), on a background thread, so the loop never waits for the network (a frame beyond the queue's bound
  is dropped and counted; states and commands never are).

The control node's heartbeat and its watch of the perception node are the shared link's
(:func:`byogg.net.link.shared_link`), opened before the session starts so the perception node is found before
the first trigger. Losing it during a request is the safe state ``worker_error`` (:mod:`byogg.net.remote`).
"""

from __future__ import annotations

import json
import logging
import queue
import threading
import time
from typing import Any

import numpy as np

from byogg.live.events import (
    CommandSent,
    FrameProcessed,
    LiveEvent,
    ReferenceReady,
    SafeState,
    Transition,
)
from byogg.net import ros
from byogg.net.keys import CAMERA_IMAGE, CAMERA_INFO, COMMAND, GRASPS, POSE, STATE, key
from byogg.net.messages import CommandMessage, StateMessage
from byogg.types import ControllerState, GraspSet

__all__ = ["StreamPublisher", "remote_overrides"]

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

