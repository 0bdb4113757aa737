"""The simulated user's reach: its parameters, the planned reach, and the tally of rejected draws.

Units: metres, degrees in the config's ``*_deg`` fields, seconds, frames; poses are
``T_a_b`` (4, 4) mapping b to a, the MuJoCo world ("mj", z up), OpenCV camera frames.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from byogg.validate import check_int, check_pair, check_positive, check_range, check_unit_interval, fail

__all__ = ["PLANNER_VERSION", "ApproachConfig", "ApproachPlan", "PlanStats"]

F64 = NDArray[np.float64]

PLANNER_VERSION = 3  # bump when plans for a given seed change


@dataclass(frozen=True)
class ApproachConfig:
    """The simulated user.

    Attributes:
        fps: frame rate, frames per second.
        start_distance_m: range of the start distance from the camera to the aim point.
        start_elevation_deg: range of the downward look angle at the start (0 = horizontal).
        start_azimuth_jitter_deg: largest azimuth difference between the start direction and the approach.
        approach_azimuth_deg: range of the approach direction's azimuth (90 = straight away from the user, +y).
        side_elevation_deg: range of the approach's downward angle for aim points high above the table.
        top_elevation_deg: range of that angle for low aim points (lying objects, balls).
        low_aim_height_m: aim points lower than this above the table get ``top_elevation_deg``.
        standoff_m: range of the final distance from the camera centre to the contact point.
        mean_speed_mps: range of the mean hand speed over the reach.
        n_frames: range of the sequence length (hold frames included).
        hold_frames: range of the still frames at the end.
        curve_fraction: range of the Bezier control length as a fraction of the start-end distance.
        speed_warp: largest amplitude of the time warp (0 = pure minimum jerk, < 1 keeps time monotone).
        wrist_roll_deg: range of the wrist rotation about the optical axis during the reach (either sign).
        initial_roll_deg: largest roll of the camera at the start (either sign).
        drift_m: range of the lateral drift amplitude.
        tremor_pos_m: range of the tremor amplitude in position.
        tremor_rot_deg: range of the tremor amplitude in rotation.
        tremor_hz: range of the tremor frequencies.
        look_offset_m: largest offset of the initial look-at point from the aim point.
        min_height_m: least camera height above the table top, along the whole path (every frame).
        corridor_halfwidth_m: half-width of the hand corridor checked along the last part of the approach.
        corridor_length_m: length of that corridor in front of the contact point.
        object_clearance_m: least distance from the camera centre to any non-target object's oriented
            bounding box, outside the final part of the reach (0 = no check).
        final_approach_m: the final part of the reach: camera positions closer than this to the contact
            point, exempt from ``object_clearance_m`` (the hand closes in on the target there).
        max_target_occluded: largest fraction of the target's surface samples hidden behind other objects
            (or the table) at any checked frame (1 = no check).
        occlusion_check_frames: frames checked for occlusion, evenly spaced over the sequence.
        occlusion_samples: target surface samples (area-uniform, quasi-random) ray-cast per checked frame.
        max_closing_width_m: the hand must close across the target where it arrives: along some direction
            across the approach, the target's section at the contact (``closing_depths_m`` behind it) is at
            most this wide and nothing else (another object, the table) lies within ``closing_reach_m`` of
            the approach line there (0 = no check). A trained user approaches a part the hand fits
            around: not a 9.5 cm face of a mustard bottle with the grasp generator's 8 cm opening, not a ball pressed against a can.
        closing_depths_m: depths behind the contact point (along the approach) where the section is measured.
        closing_reach_m: half-length of the closing line checked on each side (an open finger's reach).
        closing_angles: closing directions tried, evenly spaced over a half turn about the approach.
        max_tries: approach draws tried before giving up.
    """

    fps: float = 30.0
    start_distance_m: tuple[float, float] = (0.35, 0.7)
    start_elevation_deg: tuple[float, float] = (15.0, 45.0)
    start_azimuth_jitter_deg: float = 25.0
    approach_azimuth_deg: tuple[float, float] = (40.0, 140.0)
    side_elevation_deg: tuple[float, float] = (0.0, 30.0)
    top_elevation_deg: tuple[float, float] = (35.0, 65.0)
    low_aim_height_m: float = 0.045
    standoff_m: tuple[float, float] = (0.01, 0.03)
    mean_speed_mps: tuple[float, float] = (0.15, 0.32)
    n_frames: tuple[int, int] = (45, 90)
    hold_frames: tuple[int, int] = (3, 8)
    curve_fraction: tuple[float, float] = (0.25, 0.5)
    speed_warp: float = 0.35
    wrist_roll_deg: tuple[float, float] = (15.0, 75.0)
    initial_roll_deg: float = 12.0
    drift_m: tuple[float, float] = (0.0, 0.025)
    tremor_pos_m: tuple[float, float] = (0.0002, 0.001)
    tremor_rot_deg: tuple[float, float] = (0.05, 0.3)
    tremor_hz: tuple[float, float] = (6.0, 11.0)
    look_offset_m: float = 0.03
    min_height_m: float = 0.03
    corridor_halfwidth_m: float = 0.02
    corridor_length_m: float = 0.15
    object_clearance_m: float = 0.10
    final_approach_m: float = 0.12
    max_target_occluded: float = 0.4
    occlusion_check_frames: int = 12
    occlusion_samples: int = 64
    max_closing_width_m: float = 0.08
    closing_depths_m: tuple[float, ...] = (0.005, 0.015, 0.03)
    closing_reach_m: float = 0.06
    closing_angles: int = 12
    max_tries: int = 80

    def __post_init__(self) -> None:
        check_positive("fps", self.fps)
        for name in ("start_distance_m", "start_elevation_deg", "approach_azimuth_deg", "side_elevation_deg",
                     "top_elevation_deg", "standoff_m", "mean_speed_mps", "n_frames", "hold_frames", "curve_fraction",
                     "wrist_roll_deg", "drift_m", "tremor_pos_m", "tremor_rot_deg", "tremor_hz"):
            check_pair(name, getattr(self, name))
        for name in ("start_distance_m", "standoff_m", "mean_speed_mps"):
            check_positive(f"{name}[0]", getattr(self, name)[0])
        check_int("n_frames[0]", self.n_frames[0], min_value=2)
        check_int("hold_frames[0]", self.hold_frames[0], min_value=0)
        check_int("hold_frames[1]", self.hold_frames[1])
        if self.hold_frames[1] >= self.n_frames[0]:
            fail("n_frames/hold_frames", "hold_frames[1] < n_frames[0]", (self.n_frames, self.hold_frames))
        check_positive("max_closing_width_m", self.max_closing_width_m, allow_zero=True)
        check_positive("closing_reach_m", self.closing_reach_m)
        check_int("closing_angles", self.closing_angles, min_value=1)
        if not self.closing_depths_m:
            fail("closing_depths_m", "a non-empty tuple of depths", self.closing_depths_m)
        check_range("speed_warp", self.speed_warp, 0.0, 1.0, hi_open=True)
        for name in ("start_elevation_deg", "top_elevation_deg"):  # the camera's up is world z
            check_range(f"{name}[1]", getattr(self, name)[1], -85.0, 85.0, lo_open=True, hi_open=True, unit="deg")
        for name in ("min_height_m", "object_clearance_m", "final_approach_m"):
            check_range(name, getattr(self, name), 0.0, 1.0, hi_open=True, unit="m")
        check_unit_interval("max_target_occluded", self.max_target_occluded)
        check_int("occlusion_check_frames", self.occlusion_check_frames, min_value=1)
        check_int("occlusion_samples", self.occlusion_samples, min_value=1)
        check_int("max_tries", self.max_tries, min_value=1)


@dataclass
class PlanStats:
    """Counts of reach draws and rejections (mutable: :func:`plan_approach` adds to it).

    Attributes:
        draws: reaches drawn (accepted ones included).
        accepted: reaches returned.
        rejected: rejection reason -> count.
    """

    draws: int = 0
    accepted: int = 0
    rejected: dict[str, int] = field(default_factory=dict)

    def reject(self, reason: str, count: int = 1) -> None:
        self.rejected[reason] = self.rejected.get(reason, 0) + count

    def add(self, other: PlanStats) -> None:
        """Add another tally to this one."""
        self.draws += other.draws
        self.accepted += other.accepted
        for k, v in other.rejected.items():
            self.reject(k, v)

    @property
    def n_rejected(self) -> int:
        return int(sum(self.rejected.values()))

    def as_dict(self) -> dict:
        """Plain data: draws, accepted, rejected (total), rejected_fraction, reasons (sorted by name)."""
        return {"draws": self.draws, "accepted": self.accepted, "rejected": self.n_rejected,
                "rejected_fraction": self.n_rejected / self.draws if self.draws else 0.0,
                "reasons": dict(sorted(self.rejected.items()))}


@dataclass(frozen=True)
class ApproachPlan:
    """A planned reach, MuJoCo world frame.

    Attributes:
        T_mj_cam: (N, 4, 4) OpenCV camera poses, camera-to-world.
        aim_mj: (3,) the aim point inside the target.
        contact_mj: (3,) the contact point on the target's surface the hand arrives at.
        approach_mj: (3,) unit approach direction (from the hand towards the object).
        standoff_m: final distance from the camera centre to the contact point.
        n_hold: still frames at the end.
        roll_rad: (N,) wrist roll about the optical axis.
        params: the drawn parameters, for meta files.
    """

    T_mj_cam: F64
    aim_mj: F64
    contact_mj: F64
    approach_mj: F64
    standoff_m: float
    n_hold: int
    roll_rad: F64
    params: dict = field(default_factory=dict)
