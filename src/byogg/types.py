"""Frozen dataclasses exchanged between pipeline stages.

Every numpy field is checked (shape, dtype, finite) and made read-only in
``__post_init__``: frozen dataclasses do not protect array contents. Field names carry
units and frames (docs/design.md, "Conventions"). In a run the world frame is the camera frame of the
reference frame F0, so "cam" arrays of F0 are also world arrays.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from byogg.errors import ShapeError
from byogg.geometry.camera import Intrinsics

__all__ = [
    "RgbFrame",
    "DepthMap",
    "PointCloud",
    "GraspConvention",
    "Grasp",
    "GraspSet",
    "OdometryResult",
    "IKResult",
    "HandCommand",
    "ControllerState",
]


def _check(arr: np.ndarray, name: str, shape: tuple, dtype: type | tuple | None = None, finite: bool = False) -> np.ndarray:
    """Validate ``arr`` (None entries in ``shape`` match any size) and freeze it."""
    if not isinstance(arr, np.ndarray):
        raise ShapeError(f"{name}: expected a numpy array, got {type(arr).__name__}")
    if arr.ndim != len(shape) or any(s is not None and s != a for s, a in zip(shape, arr.shape, strict=True)):
        exp = tuple("*" if s is None else s for s in shape)
        raise ShapeError(f"{name}: expected shape {exp}, got {arr.shape}", expected=exp, actual=arr.shape)
    if dtype is not None:
        dts = dtype if isinstance(dtype, tuple) else (dtype,)
        if arr.dtype not in [np.dtype(d) for d in dts]:
            raise ShapeError(f"{name}: expected dtype {[np.dtype(d).name for d in dts]}, got {arr.dtype}")
    if finite and not np.all(np.isfinite(arr)):
        raise ShapeError(f"{name}: expected finite values, got NaN or inf")
    if arr.flags.writeable:
        arr = arr.view()
        arr.flags.writeable = False
    return arr


def _freeze(obj: object, name: str, arr: np.ndarray) -> None:
    object.__setattr__(obj, name, arr)


@dataclass(frozen=True, slots=True, kw_only=True)
class RgbFrame:
    """One camera frame.

    Attributes:
        image_rgb_u8: (H, W, 3) uint8 RGB.
        intrinsics: pinhole intrinsics of this image (its size must match).
        timestamp_s: capture time in seconds.
        index: frame index in its sequence.
        depth_sensor_m: optional (H, W) float32 depth from a sensor in metres (0 or NaN = none);
            only the ``sensor`` depth estimator reads it.
    """

    image_rgb_u8: NDArray[np.uint8]
    intrinsics: Intrinsics
    timestamp_s: float
    index: int = 0
    depth_sensor_m: NDArray[np.float32] | None = None

    def __post_init__(self) -> None:
        h, w = self.intrinsics.height_px, self.intrinsics.width_px
        _freeze(self, "image_rgb_u8", _check(self.image_rgb_u8, "image_rgb_u8", (h, w, 3), np.uint8))
        if self.depth_sensor_m is not None:
            _freeze(self, "depth_sensor_m", _check(self.depth_sensor_m, "depth_sensor_m", (h, w), np.float32))

    @property
    def size_wh(self) -> tuple[int, int]:
        return self.intrinsics.size_wh


@dataclass(frozen=True, slots=True, kw_only=True)
class DepthMap:
    """Metric depth along z for one image.

    Attributes:
        depth_m: (H, W) float32 metres; values outside ``valid_mask`` are 0.
        valid_mask: (H, W) bool, True where the depth is a measurement/prediction to trust.
        intrinsics: camera of the image.
    """

    depth_m: NDArray[np.float32]
    valid_mask: NDArray[np.bool_]
    intrinsics: Intrinsics

    def __post_init__(self) -> None:
        h, w = self.intrinsics.height_px, self.intrinsics.width_px
        d = _check(self.depth_m, "depth_m", (h, w), np.float32, finite=True)
        m = _check(self.valid_mask, "valid_mask", (h, w), np.bool_)
        _freeze(self, "depth_m", d)
        _freeze(self, "valid_mask", m)

    @classmethod
    def from_raw(cls, depth_m: np.ndarray, intrinsics: Intrinsics, *, min_m: float = 1e-3, max_m: float = np.inf) -> DepthMap:
        """Build from a raw array where 0, NaN, inf or out-of-band values mean "no value"."""
        d = np.asarray(depth_m, dtype=np.float32)
        valid = np.isfinite(d) & (d > min_m) & (d <= max_m)
        return cls(depth_m=np.where(valid, d, 0.0).astype(np.float32), valid_mask=valid, intrinsics=intrinsics)

    @property
    def valid_fraction(self) -> float:
        return float(self.valid_mask.mean())


@dataclass(frozen=True, slots=True, kw_only=True)
class PointCloud:
    """Points in the camera frame of the image they come from.

    Attributes:
        points_cam_m: (N, 3) float32 metres, camera frame.
        colors_u8: optional (N, 3) uint8 RGB.
        pixels_uv: optional (N, 2) int32 source pixel (column, row) of each point.
    """

    points_cam_m: NDArray[np.float32]
    colors_u8: NDArray[np.uint8] | None = None
    pixels_uv: NDArray[np.int32] | None = None

    def __post_init__(self) -> None:
        p = _check(self.points_cam_m, "points_cam_m", (None, 3), np.float32, finite=True)
        _freeze(self, "points_cam_m", p)
        n = p.shape[0]
        if self.colors_u8 is not None:
            _freeze(self, "colors_u8", _check(self.colors_u8, "colors_u8", (n, 3), np.uint8))
        if self.pixels_uv is not None:
            _freeze(self, "pixels_uv", _check(self.pixels_uv, "pixels_uv", (n, 2), np.int32))

    def __len__(self) -> int:
        return int(self.points_cam_m.shape[0])


@dataclass(frozen=True, slots=True)
class GraspConvention:
    """Constants of the Contact-GraspNet (Franka Panda) grasp representation, documented once.

    ``T_grasp`` has columns ``[b, a x b, a]`` and origin ``c + (w/2) b - base_to_contact_m * a``
    (the gripper base). The grasp centre used for selection is ``origin + base_to_centre_m * a``
    (between the finger pads, behind the contact line).
    """

    base_to_contact_m: float = 0.1034
    base_to_centre_m: float = 0.0584
    max_width_m: float = 0.08


@dataclass(frozen=True, slots=True, kw_only=True)
class Grasp:
    """One parallel-jaw grasp (a view of one row of a :class:`GraspSet`).

    Attributes:
        contact_m: (3,) contact point c, metres, frame of the set.
        approach: (3,) unit approach vector a (from the gripper base toward the object).
        baseline: (3,) unit baseline b (closing direction), orthogonal to ``approach``.
        width_m: opening between the fingers.
        score: confidence in [0, 1].
        convention: representation constants.
    """

    contact_m: NDArray[np.float64]
    approach: NDArray[np.float64]
    baseline: NDArray[np.float64]
    width_m: float
    score: float
    convention: GraspConvention = field(default_factory=GraspConvention)

    @property
    def T_grasp(self) -> NDArray[np.float64]:
        """(4, 4) gripper-base pose in the frame of the set: columns ``[b, a x b, a]``, origin ``c + (w/2) b - base_to_contact_m a``."""
        a, b = self.approach, self.baseline
        T = np.eye(4)
        T[:3, 0] = b
        T[:3, 1] = np.cross(a, b)
        T[:3, 2] = a
        T[:3, 3] = self.contact_m + 0.5 * self.width_m * b - self.convention.base_to_contact_m * a
        return T

    @property
    def centre_m(self) -> NDArray[np.float64]:
        """(3,) grasp centre used for selection."""
        return self.T_grasp[:3, 3] + self.convention.base_to_centre_m * self.approach


@dataclass(frozen=True, slots=True, kw_only=True)
class GraspSet:
    """N grasp candidates as arrays, in the camera frame of the cloud they come from.

    Attributes:
        contacts_m: (N, 3) float64 contact points.
        approaches: (N, 3) float64 unit approach vectors.
        baselines: (N, 3) float64 unit baselines, orthogonal to approaches.
        widths_m: (N,) float64 openings in [0, convention.max_width_m].
        scores: (N,) float64 in [0, 1].
        frame: name of the frame ("cam" = the cloud's camera; in a run, F0 = world).
        convention: representation constants.
    """

    contacts_m: NDArray[np.float64]
    approaches: NDArray[np.float64]
    baselines: NDArray[np.float64]
    widths_m: NDArray[np.float64]
    scores: NDArray[np.float64]
    frame: str = "cam"
    convention: GraspConvention = field(default_factory=GraspConvention)

    def __post_init__(self) -> None:
        c = _check(self.contacts_m, "contacts_m", (None, 3), np.float64, finite=True)
        n = c.shape[0]
        a = _check(self.approaches, "approaches", (n, 3), np.float64, finite=True)
        b = _check(self.baselines, "baselines", (n, 3), np.float64, finite=True)
        w = _check(self.widths_m, "widths_m", (n,), np.float64, finite=True)
        s = _check(self.scores, "scores", (n,), np.float64, finite=True)
        if n:
            if np.abs(np.linalg.norm(a, axis=1) - 1).max() > 1e-6 or np.abs(np.linalg.norm(b, axis=1) - 1).max() > 1e-6:
                raise ShapeError("grasps: approach and baseline vectors must be unit length")
            if np.abs(np.einsum("ij,ij->i", a, b)).max() > 1e-6:
                raise ShapeError("grasps: approach and baseline vectors must be orthogonal")
            if w.min() < 0 or w.max() > self.convention.max_width_m + 1e-9:
                raise ShapeError(f"grasps: widths must be in [0, {self.convention.max_width_m}] m")
            if s.min() < 0 or s.max() > 1:
                raise ShapeError("grasps: scores must be in [0, 1]")
        for name, arr in (("contacts_m", c), ("approaches", a), ("baselines", b), ("widths_m", w), ("scores", s)):
            _freeze(self, name, arr)

    @classmethod
    def empty(cls, frame: str = "cam") -> GraspSet:
        z3 = np.zeros((0, 3))
        return cls(contacts_m=z3, approaches=z3.copy(), baselines=z3.copy(), widths_m=np.zeros(0), scores=np.zeros(0), frame=frame)

    def __len__(self) -> int:
        return int(self.contacts_m.shape[0])

    def __getitem__(self, i: int) -> Grasp:
        return Grasp(
            contact_m=self.contacts_m[i],
            approach=self.approaches[i],
            baseline=self.baselines[i],
            width_m=float(self.widths_m[i]),
            score=float(self.scores[i]),
            convention=self.convention,
        )

    def poses(self) -> NDArray[np.float64]:
        """(N, 4, 4) gripper-base poses ``T_frame_grasp``."""
        n = len(self)
        T = np.tile(np.eye(4), (n, 1, 1))
        a, b = self.approaches, self.baselines
        T[:, :3, 0] = b
        T[:, :3, 1] = np.cross(a, b)
        T[:, :3, 2] = a
        T[:, :3, 3] = self.contacts_m + 0.5 * self.widths_m[:, None] * b - self.convention.base_to_contact_m * a
        return T

    def centres_m(self) -> NDArray[np.float64]:
        """(N, 3) grasp centres used for selection."""
        off = 0.5 * self.widths_m[:, None] * self.baselines
        return self.contacts_m + off + (self.convention.base_to_centre_m - self.convention.base_to_contact_m) * self.approaches

    def transformed(self, T_new_old: NDArray[np.float64], frame: str | None = None) -> GraspSet:
        """The same grasps in another frame: ``T_new_old`` (4, 4) rigid maps points of this set's frame to it."""
        T = np.asarray(T_new_old, dtype=np.float64)
        if T.shape != (4, 4):
            raise ShapeError(f"transformed: T_new_old must be (4, 4), got {T.shape}", expected=(4, 4), actual=T.shape)
        R, t = T[:3, :3], T[:3, 3]
        return GraspSet(
            contacts_m=self.contacts_m @ R.T + t,
            approaches=self.approaches @ R.T,
            baselines=self.baselines @ R.T,
            widths_m=self.widths_m.copy(),
            scores=self.scores.copy(),
            frame=self.frame if frame is None else frame,
            convention=self.convention,
        )

    def subset(self, idx: NDArray[np.int64]) -> GraspSet:
        idx = np.asarray(idx, dtype=np.int64)
        return GraspSet(
            contacts_m=self.contacts_m[idx].copy(),
            approaches=self.approaches[idx].copy(),
            baselines=self.baselines[idx].copy(),
            widths_m=self.widths_m[idx].copy(),
            scores=self.scores[idx].copy(),
            frame=self.frame,
            convention=self.convention,
        )


@dataclass(frozen=True, slots=True, kw_only=True)
class OdometryResult:
    """Camera pose estimate for one frame.

    Attributes:
        T_world_cam: (4, 4) camera-to-world, metric; world = camera of F0. Meaningful only
            when ``tracking_ok`` (otherwise the last good pose, never an invented one).
        tracking_ok: False when the estimator could not determine the pose of this frame.
        timestamp_s: time of the frame.
        index: frame index.
        n_tracked: number of correspondences used (inliers).
    """

    T_world_cam: NDArray[np.float64]
    tracking_ok: bool
    timestamp_s: float
    index: int = 0
    n_tracked: int = 0

    def __post_init__(self) -> None:
        _freeze(self, "T_world_cam", _check(self.T_world_cam, "T_world_cam", (4, 4), np.float64, finite=True))

    @property
    def position_m(self) -> NDArray[np.float64]:
        """(3,) camera optical centre in the world."""
        return self.T_world_cam[:3, 3]


@dataclass(frozen=True, slots=True, kw_only=True)
class IKResult:
    """Outcome of an inverse-kinematics solve (non-convergence is a result, not an error).

    Attributes:
        q_rad: (n,) joint angles, radians (inside the joint limits).
        success: True when the residual is below the tolerance.
        iterations: steps taken.
        residual: final error norm (radians for orientation tasks).
        reason: short human-readable explanation ("converged", "max_iterations", ...).
    """

    q_rad: NDArray[np.float64]
    success: bool
    iterations: int
    residual: float
    reason: str = ""

    def __post_init__(self) -> None:
        _freeze(self, "q_rad", _check(self.q_rad, "q_rad", (None,), np.float64, finite=True))


@dataclass(frozen=True, slots=True, kw_only=True)
class HandCommand:
    """A Hannes pre-shape, in model units and in command units.

    Attributes:
        wps_deg: wrist pronation-supination angle, degrees (model).
        wfe_deg: wrist flexion-extension angle, degrees (model).
        fingers: finger closure in [0, 1] (0 = open, 1 = closed).
        wps_cmd: WPS command, integer units (authors: -100..100).
        wfe_cmd: WFE command, integer units (authors: 0..100).
        fingers_cmd: finger command, integer units (authors: 0 open .. 70 closed in config).
        ik: the IK result that produced the wrist angles (None for home/hand-made commands).
    """

    wps_deg: float
    wfe_deg: float
    fingers: float
    wps_cmd: int
    wfe_cmd: int
    fingers_cmd: int
    ik: IKResult | None = None

    def as_dict(self) -> dict:
        return {
            "wps_deg": float(self.wps_deg),
            "wfe_deg": float(self.wfe_deg),
            "fingers": float(self.fingers),
            "wps_cmd": int(self.wps_cmd),
            "wfe_cmd": int(self.wfe_cmd),
            "fingers_cmd": int(self.fingers_cmd),
        }


class ControllerState(enum.Enum):
    """States of the shared-autonomy controller."""

    IDLE = "idle"
    APPROACH = "approach"
    GRASPING = "grasping"
    RELEASE = "release"
