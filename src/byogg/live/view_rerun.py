"""The live view: a session's events in rerun (``byogg live --view rerun`` / ``rerun:FILE.rrd`` / a viewer's URL).

:class:`RerunView` is a :class:`~byogg.live.events.SessionObserver`. ``handle`` only queues the event
(a few microseconds); a background thread turns it into rerun data, so the control loop never waits
for JPEG encoding or for the viewer. Frames and EMG batches are dropped (and counted in
:attr:`RerunView.dropped`) when ``max_pending`` of them wait; the rare events (start, reference,
transitions, commands, attempts, safe states, end) are never dropped.

Timelines: ``session`` (the session clock, seconds; a frame is logged at its capture time) and
``frame`` (the camera's frame counter; other events carry the latest frame's number).

Entities (the world is the attempt's F0 camera frame, OpenCV axes: x right, y down, z forward)::

    world                          ViewCoordinates RDF (static)
    world/camera                   Transform3D: T_world_cam of each tracked frame
    world/camera/image             Pinhole (the session's intrinsics, static) + the frame (JPEG)
    world/camera/image/grasps      LineStrips2D: the candidates drawn on the frame through its pose
    world/camera/image/selected    LineStrips2D: the selected candidate drawn on the frame, green
    world/trajectory               LineStrips3D: the camera path of the current attempt
    world/cloud                    Points3D: the reference cloud (world)
    world/grasps                   LineStrips3D: the candidates as grippers, red (high score) to yellow
    world/grasps/selected          LineStrips3D: the selected candidate, green
    world/reference                Transform3D: T_world_ref of the reference frame
    world/reference/image          Pinhole + the reference image (JPEG)
    world/reference/image/grasps   LineStrips2D: the candidates projected on it
    world/reference/image/selected LineStrips2D: the selected candidate projected on it
    world/reference/image/depth    DepthImage: D0 (uint16 mm, ``meter`` = 1000: the viewer shows metres)
    state                          TextLog: controller states, transitions, hand events, attempts, safe states
    emg/open, emg/close            Scalars: the EMG envelopes, every sample at its own time
    hand/wps_cmd, hand/wfe_cmd, hand/fingers_cmd   Scalars: the wrist commands sent
    approach/distance_m            Scalars: the selected candidate's distance to the camera
    timing/loop_ms                 Scalars: frame received to processed (odometry, selection, controller)
    timing/capture_to_command_ms   Scalars: capture of the frame to the command it led to
    timing/perception_ms           Scalars: the worker's time for D0, cloud and grasps
    timing/dropped_frames          Scalars: frames the camera source dropped (session total)
    timing/view_dropped            Scalars: events this view dropped (total)
    session, session/summary       TextDocument: components and configuration; the session's summary
"""

from __future__ import annotations

import collections
import json
import logging
import threading
import time
from typing import Any

import cv2
import numpy as np
from numpy.typing import NDArray

from byogg.errors import ConfigError, require_package
from byogg.geometry.camera import Intrinsics
from byogg.geometry.se3 import inverse, transform_points
from byogg.io.images import depth_to_mm_u16
from byogg.io.outputs import to_jsonable
from byogg.live.events import (
    AttemptEnded,
    CommandSent,
    EmgReceived,
    FrameProcessed,
    LiveEvent,
    ReferenceReady,
    SafeState,
    SessionEnded,
    SessionStarted,
    Transition,
)
from byogg.live.view_target import SPAWN_PORT, open_view, parse_view
from byogg.pipeline import Reference
from byogg.types import ControllerState, GraspSet
from byogg.validate import check_int, check_positive, check_range
from byogg.viz.summary import gripper_polylines

__all__ = ["ENTITIES", "RerunView"]

log = logging.getLogger(__name__)

#: Every entity path the view writes (the module docstring says what each holds).
ENTITIES = (
    "world",
    "world/camera",
    "world/camera/image",
    "world/camera/image/grasps",
    "world/camera/image/selected",
    "world/trajectory",
    "world/cloud",
    "world/grasps",
    "world/grasps/selected",
    "world/reference",
    "world/reference/image",
    "world/reference/image/grasps",
    "world/reference/image/selected",
    "world/reference/image/depth",
    "state",
    "emg/open",
    "emg/close",
    "hand/wps_cmd",
    "hand/wfe_cmd",
    "hand/fingers_cmd",
    "approach/distance_m",
    "timing/loop_ms",
    "timing/capture_to_command_ms",
    "timing/perception_ms",
    "timing/dropped_frames",
    "timing/view_dropped",
    "session",
    "session/summary",
)

#: What an attempt draws in its world; cleared when the next attempt starts.
_ATTEMPT_ENTITIES = tuple(
    e
    for e in ENTITIES
    if e.startswith(("world/trajectory", "world/cloud", "world/grasps", "world/reference"))
)
_SELECTED_RGB = (0, 230, 0)
_DROPPABLE = (FrameProcessed, EmgReceived)


class RerunView:
    """A :class:`~byogg.live.events.SessionObserver` that shows the session in rerun.

    Args:
        spec: ``"rerun"`` (spawn a viewer and stream to it), ``"rerun:FILE.rrd"`` (write FILE; its folder is
            created) or ``"rerun+http://HOST:PORT/proxy"`` (stream to a viewer or relay running there); see
            :mod:`byogg.live.view_target`.
        image_hz: the most camera images logged per second (about; 0 = every frame). Poses, timings
            and states are logged for every frame.
        jpeg_quality: JPEG quality of the logged images, 1..100.
        max_pending: frames plus EMG batches allowed to wait for the logging thread; more are dropped.
        recording_id: rerun's recording id (None: a new one).
        spawn_port: the port a spawned viewer listens on (``"rerun"``).

    Raises:
        ConfigError: a malformed ``spec`` or option.
        InputError: FILE cannot be written, or the viewer cannot be started (no ``rerun`` program, no display).
        MissingDependencyError: rerun-sdk is not installed (the ``viz`` extra).
    """

    def __init__(
        self,
        spec: str,
        *,
        image_hz: float = 15.0,
        jpeg_quality: int = 80,
        max_pending: int = 64,
        recording_id: str | None = None,
        spawn_port: int = SPAWN_PORT,
    ) -> None:
        check_positive("view image_hz", image_hz, allow_zero=True)
        check_int("view jpeg_quality", jpeg_quality, min_value=1, max_value=100)
        check_int("view max_pending", max_pending, min_value=1)
        self.target = parse_view(spec, "--view")
        if self.target.kind == "none":
            raise ConfigError("--view: 'none' is no view (make no RerunView)")
        self._rr = rr = require_package("rerun", "viz")
        blueprint = _blueprint(require_package("rerun.blueprint", "viz"))
        self._rec = rr.RecordingStream("byogg", recording_id=recording_id)
        open_view(self._rec, self.target, blueprint, spawn_port=spawn_port)
        self.image_period_s = 0.0 if image_hz == 0 else 1.0 / image_hz
        self.jpeg_quality = int(jpeg_quality)
        self.max_pending = int(max_pending)
        #: events dropped because the logging thread was behind (frames and EMG batches only).
        self.dropped = 0
        #: events logged, and the logging thread's total time for them (seconds).
        self.logged = 0
        self.log_time_s = 0.0
        self._queue: collections.deque[LiveEvent] = collections.deque()
        self._pending = 0
        self._cond = threading.Condition()
        self._closing = self._closed = False
        self._error: BaseException | None = None
        self._error_raised = False
        self._state = _ViewState()
        self._thread = threading.Thread(target=self._run, name="byogg-rerun-view", daemon=True)
        self._thread.start()

    # -- the observer protocol (the loop's thread) ---------------------------------------------------

    def handle(self, event: LiveEvent) -> None:
        """Queue ``event`` for the logging thread (never blocks on it).

        Raises:
            RuntimeError: the logging thread failed (the loop then drops this observer).
        """
        self._raise_error()
        droppable = isinstance(event, _DROPPABLE)
        with self._cond:
            if self._closing:
                return
            if droppable and self._pending >= self.max_pending:
                self.dropped += 1
                return
            self._queue.append(event)
            self._pending += droppable
            self._cond.notify()

    def close(self, timeout_s: float = 30.0) -> None:
        """Log what is queued, flush the recording (the file is complete) and disconnect; again: nothing.

        Raises:
            RuntimeError: the logging thread failed and ``handle`` did not report it yet.
        """
        check_range("view close timeout_s", timeout_s, 0.0, None)
        if self._closed:
            return
        self._closed = True
        with self._cond:
            self._closing = True
            self._cond.notify()
        self._thread.join(timeout_s)
        if self._thread.is_alive():
            log.warning(
                "rerun view: %d events still queued after %.0f s; not logged", len(self._queue), timeout_s
            )
        self._rec.flush(timeout_sec=timeout_s)
        self._rec.disconnect()
        self._raise_error()

    def __enter__(self) -> RerunView:
        return self

    def __exit__(self, *_: Any) -> None:
        self.close()

    def _raise_error(self) -> None:
        if self._error is not None and not self._error_raised:
            self._error_raised = True
            raise RuntimeError(f"rerun view: logging failed: {self._error!r}") from self._error

    # -- the logging thread ------------------------------------------------------------------------

    def _run(self) -> None:
        while True:
            with self._cond:
                while not self._queue and not self._closing:
                    self._cond.wait()
                if not self._queue:
                    return
                event = self._queue.popleft()
                self._pending -= isinstance(event, _DROPPABLE)
            t0 = time.perf_counter()
            try:
                self._log(event)
            except Exception as exc:  # handed to the loop's thread by handle()/close(), not swallowed
                self._error = exc
                with self._cond:
                    self._closing = True
                    self._queue.clear()
                return
            self.log_time_s += time.perf_counter() - t0
            self.logged += 1

    def _log(self, event: LiveEvent) -> None:
        """Turn one event into rerun data (the logging thread)."""
        if isinstance(event, FrameProcessed):
            self._log_frame(event)
        elif isinstance(event, EmgReceived):
            self._log_emg(event)
        elif isinstance(event, ReferenceReady):
            self._time(event.t_s)
            self._begin_attempt(event.attempt)
            self._log_reference(event.reference)
            self._rec.log("timing/perception_ms", self._rr.Scalars(float(event.compute_ms)))
        elif isinstance(event, Transition):
            self._time(event.t_s)
            actions = f" [{', '.join(event.actions)}]" if event.actions else ""
            self._text(f"{event.event}: {event.from_state.value} -> {event.to_state.value}{actions}")
            self._state.controller = event.to_state
        elif isinstance(event, CommandSent):
            self._log_command(event)
        elif isinstance(event, AttemptEnded):
            self._time(event.t_s)
            sel = event.result.selected
            self._text(
                f"attempt {event.attempt} ended: {event.result.status}, selected grasp "
                f"{'none' if sel is None else sel}"
            )
        elif isinstance(event, SafeState):
            self._time(event.t_s)
            detail = f" ({event.detail})" if event.detail else ""
            self._text(
                f"safe state: {event.reason}{detail}", level="INFO" if event.reason == "stopped" else "WARN"
            )
        elif isinstance(event, SessionStarted):
            self._log_start(event)
        elif isinstance(event, SessionEnded):
            self._time(event.t_s)
            self._rec.log(
                "session/summary",
                self._rr.TextDocument(
                    "```json\n" + json.dumps(to_jsonable(event.summary), indent=2) + "\n```",
                    media_type="text/markdown",
                ),
            )
            self._text("session ended")
        else:
            raise TypeError(f"rerun view: unknown event {type(event).__name__}")

    def _time(self, t_s: float, frame: int | None = None) -> None:
        self._rec.set_time("session", duration=float(t_s))
        if frame is not None:
            self._rec.set_time("frame", sequence=int(frame))

    def _text(self, text: str, level: str = "INFO") -> None:
        self._rec.log("state", self._rr.TextLog(text, level=level))

    def _jpeg(self, image_rgb_u8: NDArray[np.uint8]) -> Any:
        ok, buf = cv2.imencode(
            ".jpg",
            cv2.cvtColor(image_rgb_u8, cv2.COLOR_RGB2BGR),
            [cv2.IMWRITE_JPEG_QUALITY, self.jpeg_quality],
        )
        if not ok:
            raise RuntimeError(f"JPEG encoding failed for an image of shape {image_rgb_u8.shape}")
        return self._rr.EncodedImage(contents=buf.tobytes(), media_type="image/jpeg")

    def _log_start(self, ev: SessionStarted) -> None:
        rr, rec = self._rr, self._rec
        self._time(ev.t_s)
        rec.log("world", rr.ViewCoordinates.RDF, static=True)
        w, h = ev.size_wh
        rec.log(
            "world/camera/image",
            rr.Pinhole(
                image_from_camera=np.asarray(ev.intrinsics_K_px, dtype=np.float64),
                resolution=[w, h],
                camera_xyz=rr.ViewCoordinates.RDF,
            ),
            static=True,
        )
        comps = "\n".join(f"- {k}: `{v}`" for k, v in ev.components.items())
        config = json.dumps(to_jsonable(ev.config), indent=2)
        rec.log(
            "session",
            rr.TextDocument(
                f"## Components\n{comps}\n\nCamera: {w}x{h} at {ev.fps:g} fps\n\n"
                f"## Configuration\n```json\n{config}\n```",
                media_type="text/markdown",
            ),
        )
        self._text("session started: " + ", ".join(f"{k}={v}" for k, v in ev.components.items()))

    def _log_frame(self, ev: FrameProcessed) -> None:
        rr, rec, st = self._rr, self._rec, self._state
        f = ev.frame
        self._time(f.timestamp_s, f.index)
        self._begin_attempt(ev.attempt)
        if self.image_period_s == 0 or f.timestamp_s - st.last_image_s >= 0.8 * self.image_period_s:
            rec.log("world/camera/image", self._jpeg(f.image_rgb_u8))
            self._log_grippers_on_image(ev)
            st.last_image_s = f.timestamp_s
        if ev.T_world_cam is not None and ev.tracking_ok:
            T = np.asarray(ev.T_world_cam, dtype=np.float64)
            rec.log("world/camera", rr.Transform3D(translation=T[:3, 3], mat3x3=T[:3, :3]))
            st.path_m.append(T[:3, 3].copy())
            rec.log(
                "world/trajectory",
                rr.LineStrips3D([np.asarray(st.path_m)], colors=[(40, 120, 255)], radii=0.002),
            )
        if ev.candidate != st.candidate:
            self._log_selected(ev.candidate)
        if np.isfinite(ev.distance_m):
            rec.log("approach/distance_m", rr.Scalars(float(ev.distance_m)))
        if ev.state != st.controller:
            self._text(f"state: {ev.state.value}")
            st.controller = ev.state
        rec.log("timing/loop_ms", rr.Scalars(1e3 * (ev.processed_s - ev.received_s)))
        rec.log("timing/dropped_frames", rr.Scalars(float(ev.dropped_total)))
        rec.log("timing/view_dropped", rr.Scalars(float(self.dropped)))

    def _log_grippers_on_image(self, ev: FrameProcessed) -> None:
        """The current reference's candidates drawn on this frame's image, through its pose (with the image
        only, so that outlines and image always match)."""
        rr, rec, st = self._rr, self._rec, self._state
        if ev.T_world_cam is None or not ev.tracking_ok or st.lines_world is None or not len(st.lines_world):
            rec.log("world/camera/image/grasps", rr.Clear(recursive=False))
            rec.log("world/camera/image/selected", rr.Clear(recursive=False))
            return
        lines_px, visible = _project(st.lines_world, inverse(ev.T_world_cam), ev.frame.intrinsics)
        rec.log(
            "world/camera/image/grasps",
            rr.LineStrips2D(lines_px[visible], colors=st.colors[visible], radii=1.0, draw_order=10.0),
        )
        c = ev.candidate
        if c is not None and 0 <= c < len(visible) and visible[c]:
            rec.log(
                "world/camera/image/selected",
                rr.LineStrips2D(lines_px[c : c + 1], colors=[_SELECTED_RGB], radii=3.0, draw_order=20.0),
            )
        else:
            rec.log("world/camera/image/selected", rr.Clear(recursive=False))

    def _begin_attempt(self, attempt: int | None) -> None:
        """A new attempt has a new world (its F0): clear what the previous one drew there."""
        st = self._state
        if (
            attempt is not None and attempt != st.attempt
        ):  # IDLE frames (None) between attempts keep the last one
            for path in _ATTEMPT_ENTITIES:
                self._rec.log(path, self._rr.Clear(recursive=False))
            st.new_attempt()
            st.attempt = attempt

    def _log_emg(self, ev: EmgReceived) -> None:
        if not ev.samples:
            return
        rr = self._rr
        t = np.array([s.t_s for s in ev.samples], dtype=np.float64)
        times = [rr.TimeColumn("session", duration=t)]
        self._rec.send_columns(
            "emg/open",
            indexes=times,
            columns=rr.Scalars.columns(scalars=np.array([s.open for s in ev.samples])),
        )
        self._rec.send_columns(
            "emg/close",
            indexes=times,
            columns=rr.Scalars.columns(scalars=np.array([s.close for s in ev.samples])),
        )

    def _log_command(self, ev: CommandSent) -> None:
        rr, rec = self._rr, self._rec
        self._time(ev.t_s)
        if ev.capture_s is not None:
            rec.log("timing/capture_to_command_ms", rr.Scalars(1e3 * (ev.t_s - ev.capture_s)))
        if ev.op == "send" and ev.command is not None:
            rec.log("hand/wps_cmd", rr.Scalars(float(ev.command.wps_cmd)))
            rec.log("hand/wfe_cmd", rr.Scalars(float(ev.command.wfe_cmd)))
            rec.log("hand/fingers_cmd", rr.Scalars(float(ev.command.fingers_cmd)))
        elif ev.op == "close_fingers":
            rec.log(
                "hand/fingers_cmd", rr.Scalars(float(ev.fingers_cmd if ev.fingers_cmd is not None else 0))
            )
            self._text(f"hand: close_fingers {ev.fingers_cmd} (thumb {ev.thumb})")
        else:
            self._text(f"hand: {ev.op}")

    def _log_reference(self, ref: Reference) -> None:
        """D0, the cloud, the grasps in 3D and on the reference image (``ref.grasps`` are in the world)."""
        rr, rec, st = self._rr, self._rec, self._state
        T_ref = np.asarray(ref.T_world_ref, dtype=np.float64)
        img = ref.frame.image_rgb_u8
        K = ref.frame.intrinsics
        rec.log("world/reference", rr.Transform3D(translation=T_ref[:3, 3], mat3x3=T_ref[:3, :3]))
        rec.log(
            "world/reference/image",
            rr.Pinhole(
                image_from_camera=K.K_px,
                resolution=[K.width_px, K.height_px],
                camera_xyz=rr.ViewCoordinates.RDF,
            ),
        )
        rec.log("world/reference/image", self._jpeg(img))
        depth_mm = depth_to_mm_u16(ref.depth.depth_m)  # half the bytes of float32; NaN and <= 0 -> 0
        rec.log("world/reference/image/depth", rr.DepthImage(depth_mm, meter=1000.0))
        cloud = ref.cloud
        if len(cloud):
            colors = cloud.colors_u8
            if colors is None and cloud.pixels_uv is not None:
                colors = img[cloud.pixels_uv[:, 1], cloud.pixels_uv[:, 0]]
            rec.log(
                "world/cloud",
                rr.Points3D(transform_points(T_ref, cloud.points_cam_m), colors=colors, radii=0.0015),
            )
        else:
            rec.log("world/cloud", rr.Clear(recursive=False))
        st.grasps = ref.grasps
        st.lines_world = gripper_polylines(ref.grasps)
        st.lines_ref_px, st.visible = _project(st.lines_world, inverse(T_ref), K)
        st.colors = colors = _score_colors(ref.grasps)
        if len(ref.grasps):
            rec.log("world/grasps", rr.LineStrips3D(st.lines_world, colors=colors, radii=0.001))
            rec.log(
                "world/reference/image/grasps",
                rr.LineStrips2D(
                    st.lines_ref_px[st.visible], colors=colors[st.visible], radii=1.0, draw_order=10.0
                ),
            )
        else:
            rec.log("world/grasps", rr.Clear(recursive=False))
            rec.log("world/reference/image/grasps", rr.Clear(recursive=False))
        self._log_selected(st.candidate)

    def _log_selected(self, candidate: int | None) -> None:
        """Highlight candidate ``candidate`` of the current reference (None: no highlight)."""
        rr, rec, st = self._rr, self._rec, self._state
        st.candidate = candidate
        if candidate is None or st.lines_world is None or not 0 <= candidate < len(st.lines_world):
            rec.log("world/grasps/selected", rr.Clear(recursive=False))
            rec.log("world/reference/image/selected", rr.Clear(recursive=False))
            return
        rec.log(
            "world/grasps/selected",
            rr.LineStrips3D(st.lines_world[candidate : candidate + 1], colors=[_SELECTED_RGB], radii=0.003),
        )
        if st.visible is not None and st.visible[candidate]:
            rec.log(
                "world/reference/image/selected",
                rr.LineStrips2D(
                    st.lines_ref_px[candidate : candidate + 1],
                    colors=[_SELECTED_RGB],
                    radii=3.0,
                    draw_order=20.0,
                ),
            )
        else:
            rec.log("world/reference/image/selected", rr.Clear(recursive=False))


class _ViewState:
    """What the logging thread remembers between events."""

    def __init__(self) -> None:
        self.attempt: int | None = None  # the last attempt seen
        self.controller: ControllerState | None = None
        self.last_image_s = -np.inf
        self.new_attempt()

    def new_attempt(self) -> None:
        self.path_m: list[NDArray[np.float64]] = []
        self.candidate: int | None = None
        self.grasps: GraspSet | None = None
        self.lines_world: NDArray[np.float64] | None = None
        self.lines_ref_px: NDArray[np.float64] | None = None
        self.visible: NDArray[np.bool_] | None = None
        self.colors: NDArray[np.uint8] = np.zeros((0, 3), np.uint8)


def _project(
    lines_world: NDArray[np.float64], T_ref_world: NDArray[np.float64], K: Intrinsics
) -> tuple[NDArray[np.float64], NDArray[np.bool_]]:
    """Gripper outlines (N, L, 3) world -> (N, L, 2) pixels of the reference camera; which lie in front of it."""
    n, m = lines_world.shape[:2]
    if n == 0:
        return np.zeros((0, m, 2)), np.zeros(0, dtype=bool)
    uv, z = K.project(transform_points(T_ref_world, lines_world.reshape(-1, 3)))
    return uv.reshape(n, m, 2), np.all(z.reshape(n, m) > 0, axis=1)


def _score_colors(grasps: GraspSet) -> NDArray[np.uint8]:
    """(N, 3) RGB by score: red (1) to yellow (0), as ``summary.png`` draws them."""
    s = np.clip(np.asarray(grasps.scores, dtype=np.float64), 0.0, 1.0)
    return np.stack([np.full_like(s, 255.0), 255.0 * (1.0 - s), np.zeros_like(s)], axis=1).astype(np.uint8)


def _blueprint(rrb: Any) -> Any:
    """The viewer's layout: the 3D world; the live and the reference images; EMG, timings and the state log."""
    return rrb.Blueprint(
        rrb.Horizontal(
            rrb.Vertical(
                rrb.Spatial3DView(origin="world", name="world (F0 camera)"),
                rrb.Horizontal(
                    rrb.Spatial2DView(origin="world/camera/image", name="camera"),
                    rrb.Spatial2DView(
                        origin="world/reference/image",
                        contents=["+ $origin/**", "- $origin/depth"],
                        name="reference and its grasps",
                    ),
                    rrb.Spatial2DView(
                        origin="world/reference/image", contents=["+ $origin/depth"], name="D0"
                    ),
                ),
                row_shares=[3, 2],
            ),
            rrb.Vertical(
                rrb.TimeSeriesView(origin="emg", name="EMG"),
                rrb.TimeSeriesView(origin="timing", name="timings"),
                rrb.TimeSeriesView(origin="hand", name="hand commands"),
                rrb.TextLogView(origin="state", name="state"),
            ),
            column_shares=[3, 2],
        ),
        collapse_panels=True,
    )
