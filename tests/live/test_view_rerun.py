"""The rerun live view: a short session written to a .rrd and read back with rerun's own reader."""

from __future__ import annotations

import threading
from collections import defaultdict
from pathlib import Path

import numpy as np
import pytest

from byogg.errors import ConfigError, InputError
from byogg.geometry.camera import Intrinsics
from byogg.hw.sources import EmgSample
from byogg.live.events import (
    AttemptEnded,
    CommandSent,
    EmgReceived,
    FrameProcessed,
    ReferenceReady,
    SafeState,
    SessionEnded,
    SessionStarted,
    Transition,
)
from byogg.pipeline import Reference
from byogg.run.result import RunResult
from byogg.types import ControllerState, DepthMap, GraspSet, HandCommand, PointCloud, RgbFrame
from byogg.viz.summary import gripper_polylines

rr = pytest.importorskip("rerun")
import pyarrow as pa  # noqa: E402  (a dependency of rerun-sdk)
from rerun.chunk import RrdReader  # noqa: E402

from byogg.live.view_rerun import ENTITIES, RerunView  # noqa: E402

K = Intrinsics(fx=50.0, fy=50.0, cx=32.0, cy=24.0, width_px=64, height_px=48)
FPS = 30.0
IDLE, APPROACH = ControllerState.IDLE, ControllerState.APPROACH


def _frame(i: int) -> RgbFrame:
    rng = np.random.default_rng(i)
    return RgbFrame(
        image_rgb_u8=rng.integers(0, 255, (48, 64, 3), dtype=np.uint8),
        intrinsics=K,
        timestamp_s=0.1 + i / FPS,
        index=i,
        depth_sensor_m=np.full((48, 64), 0.5, np.float32),
    )


def _reference(frame0: RgbFrame) -> Reference:
    """Three grasps 0.5 m in front of F0 (approach +z, closing along x) and a 100-point cloud."""
    contacts = np.array([[-0.05, 0.0, 0.5], [0.0, 0.0, 0.5], [0.05, 0.02, 0.5]])
    grasps = GraspSet(
        contacts_m=contacts,
        approaches=np.tile([0.0, 0.0, 1.0], (3, 1)),
        baselines=np.tile([1.0, 0.0, 0.0], (3, 1)),
        widths_m=np.array([0.03, 0.05, 0.04]),
        scores=np.array([0.9, 0.5, 0.2]),
        frame="world",
    )
    uv = (
        np.stack(np.meshgrid(np.arange(0, 64, 6.4), np.arange(0, 48, 4.8)), -1)
        .reshape(-1, 2)
        .astype(np.int32)
    )
    pts = K.unproject(uv.astype(np.float64), np.full(len(uv), 0.5)).astype(np.float32)
    return Reference(
        frame=frame0,
        depth=DepthMap.from_raw(frame0.depth_sensor_m, K),
        cloud=PointCloud(points_cam_m=pts, pixels_uv=uv),
        grasps=grasps,
        centres_m=grasps.centres_m(),
        timings_ms={"depth": 1.0, "pointcloud": 1.0, "grasps": 5.0},
    )


def _pose(z_m: float) -> np.ndarray:
    T = np.eye(4)
    T[2, 3] = z_m
    return T


def _session() -> tuple[list, Reference]:
    """A short session: start, EMG, an idle frame, the trigger, four tracked frames with the reference
    arriving after the first, two commands, the attempt's end, the final safe state, the end."""
    frames = [_frame(i) for i in range(6)]
    ref = _reference(frames[1])
    cmd = HandCommand(wps_deg=10.0, wfe_deg=5.0, fingers=0.0, wps_cmd=11, wfe_cmd=60, fingers_cmd=0)
    ev: list = [
        SessionStarted(
            t_s=0.0,
            components={"camera": "sim", "emg": "sim", "hand": "sim"},
            config={"live": {"camera": "sim", "fps": FPS}},
            intrinsics_K_px=K.K_px,
            size_wh=(64, 48),
            fps=FPS,
        ),
        EmgReceived(t_s=0.09, samples=(EmgSample(0.05, 0.1, 0.2), EmgSample(0.07, 0.3, 0.4))),
        FrameProcessed(frame=frames[0], received_s=0.101, processed_s=0.105, state=IDLE),
        Transition(t_s=0.106, event="trigger", from_state=IDLE, to_state=APPROACH, actions=("perceive",)),
    ]
    for i in range(1, 6):
        f = frames[i]
        ev.append(
            FrameProcessed(
                frame=f,
                received_s=f.timestamp_s + 0.002,
                processed_s=f.timestamp_s + 0.010,
                state=APPROACH,
                attempt=1,
                T_world_cam=_pose(0.02 * (i - 1)),
                tracking_ok=True,
                candidate=None if i < 3 else 1,
                distance_m=0.5 - 0.02 * i,
                dropped_total=i // 2,
            )
        )
        if i == 2:
            ev.append(ReferenceReady(t_s=f.timestamp_s + 0.011, attempt=1, reference=ref, compute_ms=40.0))
        if i >= 3:
            ev.append(CommandSent(t_s=f.timestamp_s + 0.015, op="send", command=cmd, capture_s=f.timestamp_s))
    ev += [
        EmgReceived(t_s=0.3, samples=(EmgSample(0.25, 0.5, 0.6),)),
        CommandSent(t_s=0.31, op="close_fingers", fingers_cmd=70, thumb="lateral"),
        AttemptEnded(
            t_s=0.32,
            attempt=1,
            result=RunResult(
                status="grasped",
                trigger_frame=1,
                grasp_frame=4,
                reference=ref,
                poses=[],
                selected=1,
                command=cmd,
                timings_ms={},
                components={},
            ),
        ),
        CommandSent(t_s=0.33, op="go_home"),
        SafeState(t_s=0.34, reason="stopped", detail="session over", detected_s=0.335),
        SessionEnded(t_s=0.35, summary={"frames": {"received": 6, "processed": 6, "dropped": 2}}),
    ]
    return ev, ref


def _read(path: Path) -> dict[str, list[dict]]:
    """entity path -> its rows (column name -> value; ``session`` in seconds), as rerun reads the file back."""
    out: dict[str, list[dict]] = defaultdict(list)
    for chunk in RrdReader(path).stream():
        rb = chunk.to_record_batch()
        cols = {}
        for name in rb.schema.names:
            if name in ("log_time", "rerun.controls.RowId"):  # wall-clock nanoseconds, not needed here
                continue
            col = rb.column(name)
            if pa.types.is_duration(col.type):  # the session timeline, in seconds
                cols[name] = [None if v is None else v / 1e9 for v in col.cast(pa.int64()).to_pylist()]
            else:
                cols[name] = col.to_pylist()
        out[chunk.entity_path.lstrip("/")] += [
            dict(zip(cols, row, strict=True)) for row in zip(*cols.values(), strict=True)
        ]
    for rows in out.values():
        rows.sort(key=lambda r: r.get("session") or 0.0)
    return out


def _col(data: dict, entity: str, column: str) -> list:
    """The values of ``column`` in the rows of ``entity`` that have one (in session time)."""
    return [r[column] for r in data.get(entity, []) if r.get(column) is not None]


# The archetype column each entity must hold (not just a Clear).
EXPECTED = {
    "world": "ViewCoordinates:xyz",
    "world/camera": "Transform3D:translation",
    "world/camera/image": "EncodedImage:blob",
    "world/camera/image/grasps": "LineStrips2D:strips",
    "world/camera/image/selected": "LineStrips2D:strips",
    "world/trajectory": "LineStrips3D:strips",
    "world/cloud": "Points3D:positions",
    "world/grasps": "LineStrips3D:strips",
    "world/grasps/selected": "LineStrips3D:strips",
    "world/reference": "Transform3D:translation",
    "world/reference/image": "EncodedImage:blob",
    "world/reference/image/grasps": "LineStrips2D:strips",
    "world/reference/image/selected": "LineStrips2D:strips",
    "world/reference/image/depth": "DepthImage:buffer",
    "state": "TextLog:text",
    "emg/open": "Scalars:scalars",
    "emg/close": "Scalars:scalars",
    "hand/wps_cmd": "Scalars:scalars",
    "hand/wfe_cmd": "Scalars:scalars",
    "hand/fingers_cmd": "Scalars:scalars",
    "approach/distance_m": "Scalars:scalars",
    "timing/loop_ms": "Scalars:scalars",
    "timing/capture_to_command_ms": "Scalars:scalars",
    "timing/perception_ms": "Scalars:scalars",
    "timing/dropped_frames": "Scalars:scalars",
    "timing/view_dropped": "Scalars:scalars",
    "session": "TextDocument:text",
    "session/summary": "TextDocument:text",
}


def _scalars(data: dict, entity: str) -> list[float]:
    return [v[0] for v in _col(data, entity, "Scalars:scalars")]


def test_session_written_and_read_back(tmp_path: Path) -> None:
    events, ref = _session()
    path = tmp_path / "rec" / "view.rrd"  # its folder is created
    view = RerunView(f"rerun:{path}")
    for e in events:
        view.handle(e)
    view.close()
    view.close()  # a second close does nothing
    assert view.dropped == 0 and view.logged == len(events)
    data = _read(path)

    assert set(EXPECTED) == set(ENTITIES)
    for entity, column in EXPECTED.items():
        assert _col(data, entity, column), f"{entity}: no {column} rows"
    # the values: EMG every sample at its own time; the timings as defined; the grasps and the highlight
    assert _scalars(data, "emg/open") == pytest.approx([0.1, 0.3, 0.5])
    assert _col(data, "emg/close", "session") == pytest.approx([0.05, 0.07, 0.25])
    assert _scalars(data, "timing/loop_ms") == pytest.approx([4.0] + [8.0] * 5)
    assert _scalars(data, "timing/capture_to_command_ms") == pytest.approx([15.0] * 3)
    assert _scalars(data, "hand/fingers_cmd") == [0.0, 0.0, 0.0, 70.0]
    strips = _col(data, "world/grasps", "LineStrips3D:strips")
    assert len(strips[-1]) == 3
    np.testing.assert_allclose(np.array(strips[-1][1]), gripper_polylines(ref.grasps)[1], atol=1e-6)
    sel = [s for s in _col(data, "world/grasps/selected", "LineStrips3D:strips") if s]
    np.testing.assert_allclose(np.array(sel[-1][0]), gripper_polylines(ref.grasps)[1], atol=1e-6)
    sel2d = np.array(
        [s for s in _col(data, "world/reference/image/selected", "LineStrips2D:strips") if s][-1][0]
    )
    uv, _ = K.project(gripper_polylines(ref.grasps)[1])  # F0 is the reference: world = its camera
    np.testing.assert_allclose(sel2d, uv, atol=1e-3)
    buf = _col(data, "world/reference/image/depth", "DepthImage:buffer")[-1]
    meter = _col(data, "world/reference/image/depth", "DepthImage:meter")[-1]
    depth_m = np.frombuffer(bytes(buf[0]), np.uint16).reshape(48, 64) / np.asarray(meter).item()
    np.testing.assert_allclose(depth_m, ref.depth.depth_m, atol=1e-3)  # D0 in metres
    # on the live image of frame 4 (T_world_cam = 6 cm forward), through its pose
    live = np.array(_col(data, "world/camera/image/selected", "LineStrips2D:strips")[-1][0])
    np.testing.assert_allclose(
        live, K.project(gripper_polylines(ref.grasps)[1] - [0.0, 0.0, 0.06])[0], atol=1e-3
    )
    assert len(_col(data, "world/trajectory", "LineStrips3D:strips")[-1][0]) == 5  # the five tracked frames
    assert len(_col(data, "world/cloud", "Points3D:positions")[-1]) == len(ref.cloud)
    # images at most about 15 Hz: frames at 30 fps -> every other one (0, 2, 4 of 0..5)
    assert len([b for b in _col(data, "world/camera/image", "EncodedImage:blob") if b]) == 3
    texts = [t[0] for t in _col(data, "state", "TextLog:text")]
    assert any("trigger: idle -> approach" in t for t in texts)
    assert any("attempt 1 ended: grasped, selected grasp 1" in t for t in texts)
    assert any("safe state: stopped" in t for t in texts)


def test_every_image_when_unlimited(tmp_path: Path) -> None:
    events, _ = _session()
    with RerunView(f"rerun:{tmp_path / 'v.rrd'}", image_hz=0.0) as view:
        for e in events:
            view.handle(e)
    data = _read(tmp_path / "v.rrd")
    assert len([b for b in _col(data, "world/camera/image", "EncodedImage:blob") if b]) == 6


def test_handle_never_waits_frames_dropped_first(tmp_path: Path) -> None:
    """With the logging thread stuck, handle returns at once: frames and EMG beyond max_pending are
    dropped and counted; the rare events are always queued."""
    events, _ = _session()
    view = RerunView(f"rerun:{tmp_path / 'v.rrd'}", max_pending=2)
    inside, release = threading.Event(), threading.Event()
    real_log = view._log

    def stuck(event):
        inside.set()
        release.wait(5.0)
        real_log(event)

    view._log = stuck
    view.handle(events[0])  # SessionStarted: the thread takes it and waits
    assert inside.wait(5.0)
    frames = [e for e in events if isinstance(e, FrameProcessed)]
    for e in frames:
        view.handle(e)
    view.handle(events[3])  # a Transition: never dropped
    assert view.dropped == len(frames) - 2
    release.set()
    view.close()
    assert view.logged == 1 + 2 + 1


def test_logging_failure_reaches_the_loop(tmp_path: Path) -> None:
    view = RerunView(f"rerun:{tmp_path / 'v.rrd'}")

    def broken(event):
        raise ValueError("boom")

    view._log = broken
    view.handle(_session()[0][0])
    view._thread.join(5.0)
    with pytest.raises(RuntimeError, match="boom"):
        view.handle(_session()[0][1])
    view.close()  # reported once; close releases the recording


def test_bad_options() -> None:
    with pytest.raises(ConfigError, match="jpeg_quality"):
        RerunView("rerun:x.rrd", jpeg_quality=0)
    with pytest.raises(ConfigError, match="image_hz"):
        RerunView("rerun:x.rrd", image_hz=-1.0)


def test_unwritable_file(tmp_path: Path) -> None:
    (tmp_path / "afile").write_text("x")
    with pytest.raises(InputError, match="cannot write it"):
        RerunView(f"rerun:{tmp_path / 'afile' / 'view.rrd'}")


def test_reference_from_a_later_frame(tmp_path: Path) -> None:
    """A search's reference (not F0): the cloud is moved to the world, the 2-D outlines are in its camera."""
    events, ref0 = _session()
    c, s = np.cos(0.2), np.sin(0.2)
    T_world_ref = np.array(
        [[c, 0.0, s, 0.01], [0.0, 1.0, 0.0, -0.01], [-s, 0.0, c, 0.05], [0.0, 0.0, 0.0, 1.0]]
    )
    ref = Reference(
        frame=_frame(4),
        depth=ref0.depth,
        cloud=ref0.cloud,
        grasps=ref0.grasps,
        centres_m=ref0.centres_m,
        timings_ms=ref0.timings_ms,
        T_world_ref=T_world_ref,
        searches=1,
    )
    f = next(e for e in events if isinstance(e, FrameProcessed) and e.candidate == 1)
    with RerunView(f"rerun:{tmp_path / 'v.rrd'}") as view:
        for e in (events[0], ReferenceReady(t_s=0.2, attempt=1, reference=ref, compute_ms=40.0), f):
            view.handle(e)
    data = _read(tmp_path / "v.rrd")
    cloud = np.array(_col(data, "world/cloud", "Points3D:positions")[-1])
    np.testing.assert_allclose(
        cloud, ref.cloud.points_cam_m @ T_world_ref[:3, :3].T + T_world_ref[:3, 3], atol=1e-5
    )
    lines_ref = gripper_polylines(ref.grasps_in_reference())[1]
    sel2d = np.array(
        [s for s in _col(data, "world/reference/image/selected", "LineStrips2D:strips") if s][-1][0]
    )
    np.testing.assert_allclose(sel2d, K.project(lines_ref)[0], atol=1e-3)


def test_next_attempt_clears_the_previous_world(tmp_path: Path) -> None:
    events, ref = _session()
    f = next(e for e in events if isinstance(e, FrameProcessed) and e.candidate == 1)
    later = FrameProcessed(
        frame=_frame(9),
        received_s=1.0,
        processed_s=1.01,
        state=APPROACH,
        attempt=2,
        T_world_cam=np.eye(4),
        tracking_ok=True,
    )
    with RerunView(f"rerun:{tmp_path / 'v.rrd'}") as view:
        for e in (events[0], ReferenceReady(t_s=0.2, attempt=1, reference=ref, compute_ms=40.0), f, later):
            view.handle(e)
    data = _read(tmp_path / "v.rrd")
    for entity in ("world/grasps", "world/grasps/selected", "world/cloud", "world/reference/image/depth"):
        cleared = [r["session"] for r in data[entity] if r.get("Clear:is_recursive") is not None]
        assert cleared[-1] == pytest.approx(0.1 + 9 / FPS), (
            entity
        )  # (the first attempt's start cleared nothing)
