"""The view node: a control node's streams (``byogg/<hand>/...``) shown in rerun, from any machine that reaches it.

It subscribes to the ROS 2 streams (camera image and intrinsics, the camera's pose in F0, the grasps) and
byogg's own (controller state, commands, heartbeats) and logs them to a rerun recording (the ``viz`` extra;
``--view`` as for ``byogg live``: a viewer spawned here, a file, or a viewer elsewhere). Every message is
checked before it is shown (size, type, values); a bad one is dropped and counted. zenoh's callbacks only queue
the samples (the newest images: older ones are dropped when the view falls behind); one thread decodes and logs.

=================================  =====================================================================
entity                             from
=================================  =====================================================================
``world/camera``                   ``pose`` (Transform3D: the camera in F0)
``world/camera/image``             ``camera/info`` (Pinhole), ``camera/image`` (Image)
``world/grasps``                   ``grasps`` (LineStrips3D; the selected one green)
``state``                          ``state`` (TextLog: state, reason, detail)
``hand/wps_cmd`` ...               ``command`` (Scalars)
``heartbeat/perception`` ...       heartbeats (Scalars: seconds between them)
=================================  =====================================================================
"""

from __future__ import annotations

import logging
import queue
import threading
import time
from collections import deque
from typing import Any

import numpy as np
from scipy.spatial.transform import Rotation

from byogg.errors import require_package
from byogg.live.view_target import ViewTarget, open_view
from byogg.net import ros
from byogg.net.heartbeat import HeartbeatPublisher
from byogg.net.keys import CAMERA_IMAGE, CAMERA_INFO, COMMAND, GRASPS, HEARTBEAT, POSE, STATE, key
from byogg.net.messages import CommandMessage, Heartbeat, StateMessage
from byogg.net.session import NetConfig, callback, open_session
from byogg.net.wire import DropCounter, Limits, MessageError

__all__ = ["StreamView", "run_view"]

logger = logging.getLogger(__name__)

_ROS = {CAMERA_IMAGE: ros.TYPES["image"], CAMERA_INFO: ros.TYPES["camera_info"], POSE: ros.TYPES["pose"],
        GRASPS: ros.TYPES["markers"]}


def _stamp(header: Any) -> float:
    return float(header.stamp.sec) + 1e-9 * float(header.stamp.nanosec)


def _finite(*values: Any) -> bool:
    return all(np.isfinite(np.asarray(v, dtype=np.float64)).all() for v in values)


def _pose_matrix(pose: Any) -> np.ndarray:
    q = pose.orientation
    T = np.eye(4)
    T[:3, :3] = Rotation.from_quat([q.x, q.y, q.z, q.w]).as_matrix()
    T[:3, 3] = [pose.position.x, pose.position.y, pose.position.z]
    return T


class StreamView:
    """Subscribes to a hand's streams on ``session`` and logs them to the rerun recording ``rec``.

    Args:
        session: an open zenoh session.
        hand: the key prefix's hand.
        rec: a rerun ``RecordingStream`` (pointed at its target by the caller).
        limits: the size limits of what is received.
        max_images: images waiting to be logged; older ones are dropped (counted) beyond it.
    """

    def __init__(self, session: Any, hand: str, rec: Any, *, limits: Limits | None = None, max_images: int = 2) -> None:
        self.rr = require_package("rerun", "viz")
        self.rec, self.hand = rec, hand
        self.limits = limits or Limits()
        self.drops = DropCounter()
        self.shown: dict[str, int] = {}
        self._images: deque[bytes] = deque(maxlen=max_images)
        self._q: queue.Queue[Any] = queue.Queue()
        self._stop = threading.Event()
        self._last_hb: dict[str, float] = {}
        self._subs = [session.declare_subscriber(key(hand, k), callback(self._on(k)))
                      for k in (CAMERA_IMAGE, CAMERA_INFO, POSE, GRASPS, STATE, COMMAND)]
        self._subs.append(session.declare_subscriber(key(hand, HEARTBEAT, "*"), callback(self._on(HEARTBEAT))))
        self._thread = threading.Thread(target=self._run, name="byogg-view", daemon=True)
        self._thread.start()

    def _on(self, k: str) -> Any:
        def on_sample(sample: Any) -> None:
            data = sample.payload.to_bytes()
            if len(data) > self.limits.max_bytes:
                self.drops.count("oversized")
                return
            if k == CAMERA_IMAGE:
                if len(self._images) == self._images.maxlen:
                    self.drops.count("behind")
                self._images.append(data)
                self._q.put((k, None))
            else:
                self._q.put((k, data))
        return on_sample

    def _run(self) -> None:
        while not self._stop.is_set():
            try:
                k, data = self._q.get(timeout=0.1)
            except queue.Empty:
                continue
            if k == CAMERA_IMAGE:
                if not self._images:
                    continue
                data = self._images.popleft()
            try:
                self._show(k, data)
                self.shown[k] = self.shown.get(k, 0) + 1
            except MessageError as exc:
                self.drops.count(exc.reason)
            except Exception:  # noqa: BLE001  (a peer's bad CDR raises anything; the view goes on)
                self.drops.count("malformed")
                logger.debug("view: %s dropped", k, exc_info=True)

    def _ros(self, k: str, data: bytes) -> Any:
        msg = ros.deserialize(data, _ROS[k])
        header = msg.markers[0].header if k == GRASPS and msg.markers else getattr(msg, "header", None)
        if header is not None:
            self.rec.set_time("session", timestamp=_stamp(header))
        return msg

    def _show(self, k: str, data: bytes) -> None:
        rr, rec = self.rr, self.rec
        if k in _ROS:
            msg = self._ros(k, data)
            if k == CAMERA_IMAGE:
                n = int(msg.height) * int(msg.width)
                if msg.encoding != "rgb8" or n > self.limits.max_pixels or len(msg.data) != 3 * n:
                    raise MessageError("invalid", f"image: {msg.encoding} {msg.width}x{msg.height}")
                rec.log("world/camera/image", rr.Image(np.asarray(msg.data, np.uint8).reshape(msg.height, msg.width, 3)))
            elif k == CAMERA_INFO:
                K = np.asarray(msg.k, dtype=np.float64).reshape(3, 3)
                if not _finite(K) or msg.width * msg.height > self.limits.max_pixels:
                    raise MessageError("invalid", "camera_info")
                rec.log("world/camera/image", rr.Pinhole(image_from_camera=K, width=msg.width, height=msg.height))
            elif k == POSE:
                T = _pose_matrix(msg.pose)
                if not _finite(T):
                    raise MessageError("invalid", "pose")
                rec.log("world/camera", rr.Transform3D(translation=T[:3, 3], mat3x3=T[:3, :3]))
            else:
                self._grasps(msg)
            return
        if k == STATE:
            s = StateMessage.from_bytes(data, self.limits)
            rec.set_time("session", timestamp=s.t_s)
            rec.log("state", rr.TextLog(f"{s.state} {s.reason} {s.detail}".strip()))
        elif k == COMMAND:
            c = CommandMessage.from_bytes(data, self.limits)
            rec.set_time("session", timestamp=c.t_s)
            for name in ("wps_cmd", "wfe_cmd", "fingers_cmd"):
                if getattr(c, name) is not None:
                    rec.log(f"hand/{name}", rr.Scalars(float(getattr(c, name))))
        else:
            hb = Heartbeat.from_bytes(data, self.limits)
            now = time.monotonic()
            last = self._last_hb.get(hb.name)
            self._last_hb[hb.name] = now
            if last is not None:
                rec.log(f"heartbeat/{hb.node}", rr.Scalars(now - last))

    def _grasps(self, msg: Any) -> None:
        strips, colors = [], []
        for m in msg.markers[: self.limits.max_grasps]:
            if m.action != 0 or len(m.points) % 2 or len(m.points) > 64:
                continue
            T = _pose_matrix(m.pose)
            p = np.array([[q.x, q.y, q.z] for q in m.points], dtype=np.float64)
            if not _finite(T, p):
                raise MessageError("invalid", "grasps: a marker with NaN")
            w = p @ T[:3, :3].T + T[:3, 3]
            strips += [w[i:i + 2] for i in range(0, len(w), 2)]
            c = m.color
            colors += [(int(255 * c.r), int(255 * c.g), int(255 * c.b))] * (len(w) // 2)
        self.rec.log("world/grasps", self.rr.LineStrips3D(strips, colors=colors, radii=0.001))

    def close(self) -> None:
        for s in self._subs:
            try:
                s.undeclare()
            except Exception:  # noqa: BLE001  (the session closed first)
                logger.debug("view: undeclare failed", exc_info=True)
        self._stop.set()
        self._thread.join(2.0)


def run_view(net: NetConfig, target: ViewTarget, *, stop: threading.Event, duration_s: float | None = None,
             ready: Any = None) -> dict[str, Any]:
    """Show ``net``'s hand's streams until ``stop`` (or ``duration_s``); returns what was shown and dropped.

    Raises:
        MissingDependencyError: rerun (``viz``) or zenoh (``net``) missing.
        InputError: the view target cannot be opened.
    """
    rr = require_package("rerun", "viz")
    rec = rr.RecordingStream(f"byogg-{net.hand}")
    open_view(rec, target, None)
    session = open_session(net)
    view = hb = None
    try:
        view = StreamView(session, net.hand, rec)
        hb = HeartbeatPublisher(session, net.hand, "view", period_s=0.5)
        if ready is not None:
            ready(view)
        end = None if duration_s is None else time.monotonic() + duration_s
        while not stop.wait(0.1):
            if end is not None and time.monotonic() >= end:
                break
        return {"shown": dict(view.shown), "dropped": view.drops.snapshot()}
    finally:
        for what in (hb, view):
            if what is not None:
                what.close()
        session.close()
        rec.flush()
