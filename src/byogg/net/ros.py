"""The streams a ROS 2 graph reads: ROS 2 messages in CDR, built and serialised with ``rosbags``.

``rosbags`` (the ``net`` extra; a pure-Python implementation of the ROS 2 type system and its CDR encoding)
holds the message definitions (ROS 2 Humble's) and writes the bytes a DDS participant sends, 4-byte
encapsulation header included; zenoh-bridge-ros2dds forwards such payloads between zenoh keys and DDS topics
unchanged. Frames: the camera frame is the ROS optical frame (x right, y down, z forward: byogg's and OpenCV's
camera frame); the world of an attempt is its reference camera F0.

========================  =====================================  ======================================
key (``byogg/<hand>/``)   type                                   content
========================  =====================================  ======================================
``camera/image``          ``sensor_msgs/msg/Image``              the frame, ``rgb8``
``camera/info``           ``sensor_msgs/msg/CameraInfo``         K, no distortion (``plumb_bob``, zeros)
``pose``                  ``geometry_msgs/msg/PoseStamped``      the camera in F0 (``frame_id`` F0's)
``grasps``                ``visualization_msgs/msg/MarkerArray`` each grasp a gripper outline (LINE_LIST)
========================  =====================================  ======================================
"""

from __future__ import annotations

import functools
import math
from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy.spatial.transform import Rotation

from byogg.errors import require_package
from byogg.geometry.camera import Intrinsics
from byogg.types import GraspSet

__all__ = [
    "TYPES",
    "camera_frame_id",
    "camera_info_msg",
    "deserialize",
    "grasp_markers_msg",
    "image_msg",
    "pose_stamped_msg",
    "serialize",
    "world_frame_id",
]

TYPES = {
    "image": "sensor_msgs/msg/Image",
    "camera_info": "sensor_msgs/msg/CameraInfo",
    "pose": "geometry_msgs/msg/PoseStamped",
    "markers": "visualization_msgs/msg/MarkerArray",
}


@functools.cache
def _store() -> Any:
    typesys = require_package("rosbags.typesys", "net")
    return typesys.get_typestore(typesys.Stores.ROS2_HUMBLE)


def _t(name: str) -> Any:
    return _store().types[name]


def camera_frame_id(hand: str) -> str:
    """The palm camera's optical frame."""
    return f"{hand}_camera_optical_frame"


def world_frame_id(hand: str) -> str:
    """The world of the current attempt: its reference camera F0."""
    return f"{hand}_f0"


def _header(stamp_s: float, frame_id: str) -> Any:
    sec = math.floor(stamp_s)
    nsec = min(int(round((stamp_s - sec) * 1e9)), 999_999_999)
    return _t("std_msgs/msg/Header")(stamp=_t("builtin_interfaces/msg/Time")(sec=int(sec), nanosec=nsec),
                                     frame_id=frame_id)


def serialize(msg: Any) -> bytes:
    """The CDR bytes (little-endian, with the encapsulation header) of a message built here."""
    return bytes(_store().serialize_cdr(msg, msg.__msgtype__))


def deserialize(data: bytes, typename: str) -> Any:
    """A message of ``typename`` (e.g. ``sensor_msgs/msg/Image``) from its CDR bytes."""
    return _store().deserialize_cdr(data, typename)


def image_msg(rgb_u8: NDArray[np.uint8], stamp_s: float, frame_id: str) -> Any:
    """``sensor_msgs/msg/Image`` of an (H, W, 3) uint8 RGB image (``rgb8``, rows of ``3 W`` bytes)."""
    h, w = rgb_u8.shape[:2]
    return _t(TYPES["image"])(header=_header(stamp_s, frame_id), height=h, width=w, encoding="rgb8",
                              is_bigendian=0, step=3 * w, data=np.ascontiguousarray(rgb_u8).reshape(-1))


def camera_info_msg(K: Intrinsics, stamp_s: float, frame_id: str) -> Any:
    """``sensor_msgs/msg/CameraInfo`` of pinhole intrinsics (no distortion: ``plumb_bob`` with zeros)."""
    k = K.K_px
    p = np.zeros((3, 4))
    p[:, :3] = k
    roi = _t("sensor_msgs/msg/RegionOfInterest")(x_offset=0, y_offset=0, height=0, width=0, do_rectify=False)
    return _t(TYPES["camera_info"])(header=_header(stamp_s, frame_id), height=K.height_px, width=K.width_px,
                                    distortion_model="plumb_bob", d=np.zeros(5), k=k.reshape(-1),
                                    r=np.eye(3).reshape(-1), p=p.reshape(-1), binning_x=0, binning_y=0, roi=roi)


def _pose(T: NDArray[np.float64]) -> Any:
    x, y, z, w = Rotation.from_matrix(np.asarray(T)[:3, :3]).as_quat()
    t = np.asarray(T)[:3, 3]
    return _t("geometry_msgs/msg/Pose")(
        position=_t("geometry_msgs/msg/Point")(x=float(t[0]), y=float(t[1]), z=float(t[2])),
        orientation=_t("geometry_msgs/msg/Quaternion")(x=float(x), y=float(y), z=float(z), w=float(w)))


def pose_stamped_msg(T_world_cam: NDArray[np.float64], stamp_s: float, frame_id: str) -> Any:
    """``geometry_msgs/msg/PoseStamped``: the camera's pose ``T_world_cam`` (4, 4) in ``frame_id`` (the world)."""
    return _t(TYPES["pose"])(header=_header(stamp_s, frame_id), pose=_pose(T_world_cam))


def _gripper_segments(width_m: float, base_to_contact_m: float) -> NDArray[np.float64]:
    """(8, 3) endpoints of the 4 segments of a gripper outline in its frame (x: baseline, z: approach; the
    fingertips at ``z = base_to_contact_m``, 4 cm fingers)."""
    h, palm = 0.5 * width_m, max(0.0, base_to_contact_m - 0.04)
    return np.array([[0, 0, 0], [0, 0, palm],  # stem
                     [-h, 0, palm], [h, 0, palm],  # palm
                     [-h, 0, palm], [-h, 0, base_to_contact_m],  # fingers
                     [h, 0, palm], [h, 0, base_to_contact_m]], dtype=np.float64)


def grasp_markers_msg(grasps: GraspSet, stamp_s: float, frame_id: str, *, ns: str = "grasps",
                      selected: int | None = None) -> Any:
    """``visualization_msgs/msg/MarkerArray``: a DELETEALL (the previous set goes), then one LINE_LIST marker per
    grasp (id = its index) outlining the gripper, red (score 1) to yellow (score 0); ``selected`` green."""
    M = _t("visualization_msgs/msg/Marker")
    Point, Color = _t("geometry_msgs/msg/Point"), _t("std_msgs/msg/ColorRGBA")
    Vector3, Duration = _t("geometry_msgs/msg/Vector3"), _t("builtin_interfaces/msg/Duration")
    header = _header(stamp_s, frame_id)

    def marker(i: int, action: int, points: list, color: Any, pose: Any) -> Any:
        return M(header=header, ns=ns, id=i, type=M.LINE_LIST, action=action, pose=pose,
                 scale=Vector3(x=0.002, y=0.0, z=0.0), color=color, lifetime=Duration(sec=0, nanosec=0),
                 frame_locked=False, points=points, colors=[], texture_resource="",
                 texture=_t("sensor_msgs/msg/CompressedImage")(header=header, format="", data=np.zeros(0, np.uint8)),
                 uv_coordinates=[], text="", mesh_resource="",
                 mesh_file=_t("visualization_msgs/msg/MeshFile")(filename="", data=np.zeros(0, np.uint8)),
                 mesh_use_embedded_materials=False)

    identity = _pose(np.eye(4))
    out = [marker(0, M.DELETEALL, [], Color(r=0.0, g=0.0, b=0.0, a=0.0), identity)]
    poses = grasps.poses()
    for i in range(len(grasps)):
        seg = _gripper_segments(float(grasps.widths_m[i]), grasps.convention.base_to_contact_m)
        s = float(grasps.scores[i])
        color = Color(r=0.0, g=1.0, b=0.0, a=1.0) if i == selected else Color(r=1.0, g=float(1.0 - s), b=0.0, a=1.0)
        out.append(marker(i, M.ADD, [Point(x=float(p[0]), y=float(p[1]), z=float(p[2])) for p in seg], color,
                          _pose(poses[i])))
    return _t(TYPES["markers"])(markers=out)
