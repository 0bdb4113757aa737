"""The control node's streams through zenoh: what a ROS 2 reader decodes (rosbags) is what the session had, and
the view node shows them and drops what is bad."""

from __future__ import annotations

import socket
import threading
import time

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

pytest.importorskip("zenoh")
pytest.importorskip("rosbags")

from byogg.geometry.camera import Intrinsics  # noqa: E402
from byogg.live.events import CommandSent, FrameProcessed, ReferenceReady, SafeState, Transition  # noqa: E402
from byogg.net import ros  # noqa: E402
from byogg.net.keys import CAMERA_IMAGE, GRASPS, POSE, STATE, key  # noqa: E402
from byogg.net.messages import StateMessage  # noqa: E402
from byogg.net.session import NetConfig, callback, open_session  # noqa: E402
from byogg.net.wire import Limits  # noqa: E402
from byogg.nodes.control import StreamPublisher, remote_overrides  # noqa: E402
from byogg.pipeline import Reference  # noqa: E402
from byogg.types import ControllerState, DepthMap, GraspSet, HandCommand, PointCloud, RgbFrame  # noqa: E402

K = Intrinsics(fx=200.0, fy=200.0, cx=40.0, cy=30.0, width_px=80, height_px=60)
S = ControllerState


def _endpoint() -> str:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return f"tcp/127.0.0.1:{s.getsockname()[1]}"


def _events():
    rng = np.random.default_rng(0)
    frames = [RgbFrame(image_rgb_u8=rng.integers(0, 256, (60, 80, 3), dtype=np.uint8), intrinsics=K,
                       timestamp_s=10.0 + i / 30, index=i) for i in range(3)]
    g = GraspSet(contacts_m=np.array([[0.0, 0.0, 0.4], [0.05, 0.0, 0.4]]), approaches=np.tile([0, 0, 1.0], (2, 1)),
                 baselines=np.tile([1.0, 0, 0], (2, 1)), widths_m=np.array([0.03, 0.04]), scores=np.array([0.9, 0.4]))
    depth = DepthMap.from_raw(np.full((60, 80), 0.4, np.float32), K)
    ref = Reference(frame=frames[0], depth=depth, cloud=PointCloud(points_cam_m=np.zeros((1, 3), np.float32)),
                    grasps=g, centres_m=g.centres_m(), timings_ms={})
    T = np.eye(4)
    T[:3, :3] = Rotation.from_euler("z", 0.2).as_matrix()
    T[:3, 3] = [0.01, 0.02, 0.05]
    cmd = HandCommand(wps_deg=10.0, wfe_deg=5.0, fingers=0.0, wps_cmd=12, wfe_cmd=40, fingers_cmd=0)
    return frames, T, [
        Transition(t_s=10.0, event="trigger", from_state=S.IDLE, to_state=S.APPROACH),
        FrameProcessed(frame=frames[0], received_s=10.0, processed_s=10.0, state=S.APPROACH, attempt=1,
                       T_world_cam=np.eye(4), tracking_ok=True),
        ReferenceReady(t_s=10.2, attempt=1, reference=ref, compute_ms=150.0),
        FrameProcessed(frame=frames[1], received_s=10.3, processed_s=10.3, state=S.APPROACH, attempt=1,
                       T_world_cam=T, tracking_ok=True, candidate=1),
        CommandSent(t_s=10.31, op="send", command=cmd, capture_s=10.0 + 1 / 30),
        SafeState(t_s=10.5, reason="worker_error", detail="perception lost"),
    ]


def test_the_published_streams_decode_to_what_the_session_had():
    ep = _endpoint()
    pub_session = open_session(NetConfig(listen=(ep,)))
    sub_session = open_session(NetConfig(connect=(ep,)))
    got: dict[str, list[bytes]] = {}
    lock = threading.Lock()

    def keep(k):
        def on(sample):
            with lock:
                got.setdefault(k, []).append(sample.payload.to_bytes())
        return on

    subs = [sub_session.declare_subscriber(key("hannes", k), callback(keep(k))) for k in (CAMERA_IMAGE, POSE, GRASPS,
                                                                                          STATE)]
    time.sleep(0.5)
    pub = StreamPublisher(pub_session, "hannes", image_hz=100.0, wall_offset_s=1000.0)
    frames, T, events = _events()
    for e in events:
        pub.handle(e)
    pub.close()
    deadline = time.monotonic() + 5.0
    while time.monotonic() < deadline and len(got.get(STATE, [])) < 2:
        time.sleep(0.01)
    time.sleep(0.2)
    try:
        img = [ros.deserialize(b, "sensor_msgs/msg/Image") for b in got[CAMERA_IMAGE]]
        assert len(img) == 2 and img[0].header.frame_id == "hannes_camera_optical_frame"
        np.testing.assert_array_equal(np.asarray(img[1].data).reshape(60, 80, 3), frames[1].image_rgb_u8)
        assert abs(img[1].header.stamp.sec + 1e-9 * img[1].header.stamp.nanosec - (1010.0 + 1 / 30)) < 1e-6
        poses = [ros.deserialize(b, "geometry_msgs/msg/PoseStamped") for b in got[POSE]]
        p = poses[-1].pose.position
        np.testing.assert_allclose([p.x, p.y, p.z], T[:3, 3])
        assert poses[-1].header.frame_id == "hannes_f0"
        markers = [ros.deserialize(b, "visualization_msgs/msg/MarkerArray") for b in got[GRASPS]]
        assert len(markers) == 2 and len(markers[0].markers) == 3  # the reference's, then with the candidate
        assert markers[1].markers[2].color.g == 1.0  # candidate 1 selected: green
        states = [StateMessage.from_bytes(b, Limits()) for b in got[STATE]]
        assert [(s.state, s.reason) for s in states] == [("approach", "trigger"), ("approach", "worker_error")]
    finally:
        for s in subs:
            s.undeclare()
        sub_session.close()
        pub_session.close()


def test_the_view_shows_the_streams_and_drops_bad_ones(tmp_path):
    rr = pytest.importorskip("rerun")
    from byogg.nodes.view import StreamView

    ep = _endpoint()
    pub_session = open_session(NetConfig(listen=(ep,)))
    view_session = open_session(NetConfig(connect=(ep,)))
    rec = rr.RecordingStream("byogg-test")
    rec.save(tmp_path / "view.rrd")
    view = StreamView(view_session, "hannes", rec)
    time.sleep(0.5)
    try:
        pub = StreamPublisher(pub_session, "hannes", image_hz=100.0)
        for e in _events()[2]:
            pub.handle(e)
        pub.close()
        deadline = time.monotonic() + 5.0
        while time.monotonic() < deadline and view.shown.get("state", 0) < 2:
            time.sleep(0.01)
        raw = pub_session.declare_publisher(key("hannes", CAMERA_IMAGE))
        raw.put(b"\x00\x01\x00\x00garbage")
        big = ros.serialize(ros.image_msg(np.zeros((60, 80, 3), np.uint8), 1.0, "c"))
        raw.put(big[:-10])  # cut
        deadline = time.monotonic() + 5.0
        while time.monotonic() < deadline and view.drops.total < 2:
            time.sleep(0.01)
        assert view.shown.get(CAMERA_IMAGE, 0) >= 1 and view.shown.get("camera/info", 0) >= 1
        assert view.shown.get(POSE) == 2 and view.shown.get(GRASPS) == 2 and view.shown.get("command") == 1
        assert view.drops.snapshot() == {"malformed": 2}
    finally:
        view.close()
        rec.flush()
        view_session.close()
        pub_session.close()
    assert (tmp_path / "view.rrd").stat().st_size > 1000


def test_remote_overrides_go_to_the_remote_stages_only():
    out = remote_overrides({"depth": "sensor", "grasps": "remote"},
                           {"connect": ("tcp/127.0.0.1:1",), "image_encoding": "png", "timeout_s": 1.0})
    assert out == ['pipeline.grasps.params.connect=["tcp/127.0.0.1:1"]', "pipeline.grasps.params.timeout_s=1.0"]
