"""The ROS 2 streams: CDR bytes that rosbags (a ROS-independent CDR implementation) decodes into the ROS 2 types
with the values byogg put in."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

pytest.importorskip("rosbags")

from byogg.geometry.camera import Intrinsics  # noqa: E402
from byogg.net import ros  # noqa: E402
from byogg.net.keys import CAMERA_IMAGE, key, ros_topic  # noqa: E402
from byogg.types import GraspSet  # noqa: E402

K = Intrinsics(fx=612.5, fy=611.0, cx=319.5, cy=241.25, width_px=640, height_px=480)


def test_image_decodes_to_sensor_msgs_image():
    rgb = np.random.default_rng(0).integers(0, 256, (480, 640, 3), dtype=np.uint8)
    data = ros.serialize(ros.image_msg(rgb, 1234.000000123, "hannes_camera_optical_frame"))
    assert data[:4] == b"\x00\x01\x00\x00"  # CDR little-endian encapsulation, as DDS sends it
    m = ros.deserialize(data, "sensor_msgs/msg/Image")
    assert m.__msgtype__ == "sensor_msgs/msg/Image"
    assert (m.height, m.width, m.encoding, m.step, m.is_bigendian) == (480, 640, "rgb8", 1920, 0)
    assert (m.header.stamp.sec, m.header.stamp.nanosec) == (1234, 123)
    assert m.header.frame_id == "hannes_camera_optical_frame"
    np.testing.assert_array_equal(np.asarray(m.data).reshape(480, 640, 3), rgb)


def test_camera_info_decodes_with_k_and_p():
    m = ros.deserialize(ros.serialize(ros.camera_info_msg(K, 2.5, "cam")), "sensor_msgs/msg/CameraInfo")
    assert m.__msgtype__ == "sensor_msgs/msg/CameraInfo" and (m.width, m.height) == (640, 480)
    np.testing.assert_array_equal(np.asarray(m.k).reshape(3, 3), K.K_px)
    P = np.asarray(m.p).reshape(3, 4)
    np.testing.assert_array_equal(P[:, :3], K.K_px)
    np.testing.assert_array_equal(P[:, 3], 0.0)
    np.testing.assert_array_equal(np.asarray(m.r).reshape(3, 3), np.eye(3))
    assert m.distortion_model == "plumb_bob" and np.all(np.asarray(m.d) == 0)


def test_pose_stamped_decodes_to_the_camera_pose():
    T = np.eye(4)
    T[:3, :3] = Rotation.from_euler("xyz", [0.3, -0.2, 1.1]).as_matrix()
    T[:3, 3] = [0.1, -0.05, 0.42]
    m = ros.deserialize(ros.serialize(ros.pose_stamped_msg(T, 3.0, "hannes_f0")), "geometry_msgs/msg/PoseStamped")
    assert m.__msgtype__ == "geometry_msgs/msg/PoseStamped" and m.header.frame_id == "hannes_f0"
    p, q = m.pose.position, m.pose.orientation
    np.testing.assert_allclose([p.x, p.y, p.z], T[:3, 3])
    np.testing.assert_allclose(Rotation.from_quat([q.x, q.y, q.z, q.w]).as_matrix(), T[:3, :3], atol=1e-12)


def test_grasp_markers_decode_to_a_marker_array():
    a = np.array([[0, 0, 1.0], [0, 1.0, 0]])
    b = np.array([[1.0, 0, 0], [0, 0, 1.0]])
    g = GraspSet(contacts_m=np.array([[0.0, 0.0, 0.5], [0.1, 0.0, 0.4]]), approaches=a, baselines=b,
                 widths_m=np.array([0.04, 0.06]), scores=np.array([1.0, 0.25]))
    m = ros.deserialize(ros.serialize(ros.grasp_markers_msg(g, 4.0, "hannes_f0", selected=1)),
                        "visualization_msgs/msg/MarkerArray")
    assert m.__msgtype__ == "visualization_msgs/msg/MarkerArray" and len(m.markers) == 3
    clear, first, second = m.markers
    assert clear.action == 3  # DELETEALL: the previous set goes
    assert first.type == 5 and first.action == 0 and first.id == 0  # LINE_LIST, ADD
    assert (first.color.r, first.color.g) == (1.0, 0.0)  # score 1: red
    assert (second.color.r, second.color.g, second.color.b) == (0.0, 1.0, 0.0)  # the selected one: green
    # the marker's pose is the gripper base (GraspSet.poses), its points the outline in that frame
    T = g.poses()[0]
    pos = first.pose.position
    np.testing.assert_allclose([pos.x, pos.y, pos.z], T[:3, 3])
    tips = np.array([[p.x, p.y, p.z] for p in first.points])[[5, 7]]
    world = tips @ T[:3, :3].T + T[:3, 3]
    # the fingertips are the contact and the point a width along the baseline from it
    np.testing.assert_allclose(sorted(world[:, 0]), [0.0, 0.04], atol=1e-12)
    np.testing.assert_allclose(world[:, 2], 0.5, atol=1e-12)


def test_keys_are_the_bridges_topics():
    assert key("hannes", CAMERA_IMAGE) == "byogg/hannes/camera/image"
    assert ros_topic("hannes", CAMERA_IMAGE) == "/byogg/hannes/camera/image"
