"""Pure-numpy geometry: SE(3)/SO(3) helpers and the pinhole camera.

Conventions (docs/design.md §4): metres and radians; OpenCV camera frame (x right, y down,
z forward); ``T_a_b`` (4, 4) maps b-coordinates to a-coordinates with column vectors,
``p_a = T_a_b @ p_b``; quaternions in files are ``xyzw`` (TUM).
"""

from byogg.geometry.camera import Intrinsics
from byogg.geometry.se3 import (
    axis_angle_from_matrix,
    compose,
    inverse,
    make_T,
    matrix_from_axis_angle,
    matrix_from_quat_xyzw,
    quat_xyzw_from_matrix,
    rot_x,
    rot_y,
    rot_z,
    se3_exp,
    se3_log,
    so3_exp,
    so3_log,
    transform_points,
)

__all__ = [
    "Intrinsics",
    "axis_angle_from_matrix",
    "compose",
    "inverse",
    "make_T",
    "matrix_from_axis_angle",
    "matrix_from_quat_xyzw",
    "quat_xyzw_from_matrix",
    "rot_x",
    "rot_y",
    "rot_z",
    "se3_exp",
    "se3_log",
    "so3_exp",
    "so3_log",
    "transform_points",
]
