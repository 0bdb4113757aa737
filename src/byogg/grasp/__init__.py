"""Grasp stage: point cloud (camera frame) -> parallel-jaw grasps (Contact-GraspNet representation).

Importing this package registers the embedded generators (``antipodal``, ``contact_graspnet``, ``file``) and
``remote`` (a perception node's).
"""

from byogg.grasp import antipodal as _antipodal  # noqa: F401  (registers "antipodal")
from byogg.grasp import contact_graspnet as _contact_graspnet  # noqa: F401  (registers "contact_graspnet")
from byogg.grasp import remote as _remote  # noqa: F401  (registers "remote"; zenoh only when created)
from byogg.grasp.antipodal import AntipodalConfig, AntipodalGraspGenerator, select_grasps
from byogg.grasp.base import GRASP, GraspGenerator
from byogg.grasp.formats import file_generator as _file_generator  # noqa: F401  (registers "file")
from byogg.grasp.gripper import ParallelJawGripper, count_collisions

__all__ = [
    "GRASP",
    "GraspGenerator",
    "AntipodalConfig",
    "AntipodalGraspGenerator",
    "ParallelJawGripper",
    "count_collisions",
    "select_grasps",
]
