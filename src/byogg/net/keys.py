"""Key expressions, all under ``byogg/<hand>/`` (``docs/nodes.md`` lists them with their message types).

zenoh-bridge-ros2dds maps a ROS 2 topic ``/a/b`` to the key ``a/b``: the ROS 2 streams here are the topics
``/byogg/<hand>/camera/image`` and so on for a ROS 2 graph behind that bridge.
"""

from __future__ import annotations

__all__ = [
    "ALIVE",
    "CAMERA_IMAGE",
    "CAMERA_INFO",
    "COMMAND",
    "GRASPS",
    "HEARTBEAT",
    "PERCEPTION_DEPTH",
    "PERCEPTION_GRASPS",
    "POSE",
    "STATE",
    "key",
    "ros_topic",
]

# ROS 2 streams (CDR): sensor_msgs/Image, sensor_msgs/CameraInfo, geometry_msgs/PoseStamped,
# visualization_msgs/MarkerArray
CAMERA_IMAGE = "camera/image"
CAMERA_INFO = "camera/info"
POSE = "pose"
GRASPS = "grasps"
# byogg's own messages (schema-versioned, byogg.net.messages)
STATE = "state"
COMMAND = "command"
HEARTBEAT = "heartbeat"  # heartbeat/<node>
ALIVE = "alive"  # alive/<node>/<name>: a zenoh liveliness token per node instance
PERCEPTION_DEPTH = "perception/depth"  # a queryable: DepthRequest -> DepthReply
PERCEPTION_GRASPS = "perception/grasps"  # a queryable: GraspRequest -> GraspReply


def key(hand: str, *parts: str) -> str:
    """``byogg/<hand>/<parts...>`` (``hand`` as :class:`byogg.net.session.NetConfig` checks it)."""
    return "/".join(("byogg", hand, *parts))


def ros_topic(hand: str, *parts: str) -> str:
    """The ROS 2 topic a zenoh-bridge-ros2dds shows the key of ``parts`` as."""
    return "/" + key(hand, *parts)
