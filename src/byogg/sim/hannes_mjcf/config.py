"""Geometry, actuators and contact parameters of the simulated Hannes hand, and its grasp frame.

Frames and units: metres, radians (degrees in the config's ``*_deg`` fields). The grasp frame
``H`` is fixed to the hand: z_H the grasp approach, x_H the closing direction (fingers on +x_H,
thumb on -x_H), origin G the point the hand closes on, ``grasp_depth_m`` in front of the palm
(:func:`grasp_frame_in_ee`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from byogg.geometry.se3 import make_T, rot_y, rot_z
from byogg.hand.hannes import HannesConfig, rotation_from_intrinsic_euler_zyx_deg
from byogg.validate import check_one_of, check_pair, check_positive, check_range, fail

__all__ = ["HAND_GROUP", "PREFIX", "HannesMjcfConfig", "grasp_frame_in_ee"]

F64 = NDArray[np.float64]

HAND_GROUP = 3  # geom group of the hand (renders for the pipeline leave it out)
PREFIX = "hannes_"  # the names of the hand's bodies, joints, geoms and actuators start with this


@dataclass(frozen=True)
class HannesMjcfConfig:
    """Geometry, actuators and contact parameters of the simulated Hannes hand.

    Attributes:
        grasp_depth_m: palm surface to the grasp centre G along the approach z_H.
        palm_half_m: half sizes (x_H, y_H, z_H) of the palm box.
        finger_hinge_x_m: x_H of the finger MCP hinges (the thumb is on the other side).
        finger_spacing_m: distance between neighbouring fingers along y_H.
        finger_radius_m: finger capsule radius.
        finger_lengths_m: (proximal, distal) phalanx lengths.
        distal_coupling: distal joint angle = this times the MCP angle past open (joint equality; the open
            finger is straight).
        finger_open_deg: MCP angle at the open command (negative = away from the thumb: at -70 deg the open,
            straight fingers lie back towards the palm plane with their tips level with G, as an open hand's
            extended fingers; they do not stick out in front of the palm like gripper jaws).
        finger_closed_deg: MCP angle at the closed end of the command range (``fingers_cmd_limits[1]``).
        finger_knots: interior ``(command, MCP angle deg)`` knots of the piecewise-linear command map. The
            authors' width map (``95 - 875 w``, offset 25) is a *closing target* past the object; the knots
            put ``cmd(w)`` 23-58 deg past the MCP angle at which the fingers touch a w-wide object centred on
            G (measured on this hand: 8 deg for 73 mm, 13 deg for 58 mm, 20 deg for 40 mm), so the grip
            squeezes (``tests/sim/test_hannes_mjcf.py``).
        thumb_hinge_x_m: x_H of the thumb hinge.
        thumb_y_m: y_H of the thumb (between the index and middle fingers).
        thumb_length_m: thumb capsule length.
        thumb_radius_m: thumb capsule radius.
        thumb_positions_deg: thumb pre-shape -> hinge angle (positive = towards the fingers).
        thumb_flex_deg: the thumb also flexes with the finger motor (Hannes: one motor): its target is the
            pre-shape angle plus this times the finger closure fraction (0 open .. 1 at the closed command).
        home_thumb: thumb position at home (authors: ``lateral``).
        finger_kp: finger servo stiffness, N m / rad.
        finger_torque_nm: finger servo torque limit (bounds the grip force).
        thumb_kp: thumb servo stiffness, N m / rad.
        thumb_torque_nm: thumb servo torque limit.
        wrist_kp: wrist servo stiffness, N m / rad.
        wrist_torque_nm: wrist servo torque limit.
        wrist_speed_dps: largest wrist joint speed (targets are rate-limited), deg/s.
        finger_speed_dps: largest finger MCP speed, deg/s (about 1.1 s from open to closed).
        friction: (sliding, torsional, rolling) friction of the hand's contact geoms.
        condim: contact dimensionality of the hand's geoms.
        solref: contact solref of the hand's geoms.
        solimp: contact solimp of the hand's geoms.
        hand_mass_kg: mass of the hand (palm + fingers + thumb), gravity-compensated (the user holds it).
        park_m: where the forearm waits before a trial (MuJoCo world), metres.
    """

    grasp_depth_m: float = 0.045
    palm_half_m: tuple[float, float, float] = (0.055, 0.045, 0.008)
    finger_hinge_x_m: float = 0.058
    finger_spacing_m: float = 0.019
    finger_radius_m: float = 0.009
    finger_lengths_m: tuple[float, float] = (0.046, 0.034)
    distal_coupling: float = 0.5
    finger_open_deg: float = -70.0
    finger_closed_deg: float = 100.0
    finger_knots: tuple[tuple[float, float], ...] = ((25.0, 28.0), (45.0, 45.0))
    thumb_hinge_x_m: float = -0.058
    thumb_y_m: float = 0.0
    thumb_length_m: float = 0.075
    thumb_radius_m: float = 0.011
    thumb_positions_deg: tuple[tuple[str, float], ...] = (("lateral", -55.0), ("pinch", 12.0), ("power", 5.0))
    thumb_flex_deg: float = 30.0
    home_thumb: str = "lateral"
    finger_kp: float = 30.0
    finger_torque_nm: float = 1.6
    thumb_kp: float = 12.0
    thumb_torque_nm: float = 1.2
    wrist_kp: float = 80.0
    wrist_torque_nm: float = 8.0
    wrist_speed_dps: float = 90.0
    finger_speed_dps: float = 150.0
    friction: tuple[float, float, float] = (1.1, 0.02, 0.001)
    condim: int = 4
    solref: tuple[float, float] = (0.004, 1.0)
    solimp: tuple[float, float, float, float, float] = (0.95, 0.99, 0.001, 0.5, 2.0)
    hand_mass_kg: float = 0.45
    park_m: tuple[float, float, float] = (0.0, 0.0, 3.5)

    def __post_init__(self) -> None:
        pos = (
            "grasp_depth_m",
            "finger_radius_m",
            "thumb_length_m",
            "thumb_radius_m",
            "finger_kp",
            "finger_torque_nm",
            "thumb_kp",
            "thumb_torque_nm",
            "wrist_kp",
            "wrist_torque_nm",
            "wrist_speed_dps",
            "finger_speed_dps",
            "hand_mass_kg",
            "finger_spacing_m",
        )
        for name in pos:
            check_positive(f"sim.hannes.{name}", getattr(self, name))
        check_pair("sim.hannes.finger_open_deg/closed_deg", (self.finger_open_deg, self.finger_closed_deg), strict=True)
        check_positive("sim.hannes.finger_hinge_x_m", self.finger_hinge_x_m)  # the fingers at x > 0
        check_range("sim.hannes.thumb_hinge_x_m", self.thumb_hinge_x_m, hi=0.0, hi_open=True)  # the thumb at x < 0
        check_one_of("sim.hannes.home_thumb", self.home_thumb, [n for n, _ in self.thumb_positions_deg])
        check_one_of("sim.hannes.condim", self.condim, (1, 3, 4, 6))
        xs = [k for k, _ in self.finger_knots]
        ys = [self.finger_open_deg] + [a for _, a in self.finger_knots] + [self.finger_closed_deg]
        if xs != sorted(xs) or ys != sorted(ys):
            fail("sim.hannes.finger_knots", "increasing commands and angles", self.finger_knots)
        check_range("sim.hannes.distal_coupling", self.distal_coupling, 0.0, 2.0)

    @property
    def thumb_angles_deg(self) -> dict[str, float]:
        return dict(self.thumb_positions_deg)


def grasp_frame_in_ee(hand: HannesConfig, cfg: HannesMjcfConfig) -> F64:
    """``T_ee_H`` (4, 4): the grasp frame (approach z, closing x, origin G) in the hand (end-effector) frame.

    The rotation is the gripper orientation the authors' correction puts on the hand at home; G lies
    ``grasp_depth_m`` along the approach from the camera (the camera sits in the palm).
    """
    R_ee_cam = rotation_from_intrinsic_euler_zyx_deg(*hand.eul_e2c_deg)
    R_corr = rot_z(math.radians(hand.grasp_correction_rz_deg)) @ rot_y(
        math.radians(hand.grasp_correction_ry_deg)
    )
    R = R_ee_cam @ R_corr.T
    return make_T(R, np.asarray(hand.t_e2c_m, dtype=np.float64) + cfg.grasp_depth_m * R[:, 2])
