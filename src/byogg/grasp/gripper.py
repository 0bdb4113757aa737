"""Box model of the parallel-jaw gripper of the Contact-GraspNet representation (Franka Panda).

CONVENTIONS (``docs/design.md``, Conventions; :class:`byogg.types.GraspConvention`): the gripper frame has axes
``x = b`` (baseline, closing direction), ``y = a x b``, ``z = a`` (approach) and its origin at
the gripper base, ``c + (w/2) b - base_to_contact_m * a``. Column vectors,
``p_grasp = inv(T_cam_grasp) @ p_cam``. Metres.

Three axis-aligned boxes in that frame (Panda dimensions, as Contact-GraspNet's gripper control points):

* two fingers: ``x`` in ``[w/2, w/2 + t]`` and ``[-w/2 - t, -w/2]`` (t = finger thickness),
  ``|y| <= finger_width_m / 2``, ``z`` in ``[finger_base_z_m, finger_tip_z_m]``
  = [0.0584, 0.10527] (finger bases to finger tips);
* the palm (hand body): ``|x| <= palm_width_m / 2``, ``|y| <= palm_depth_m / 2``,
  ``z`` in ``[palm_base_z_m, finger_base_z_m]``.

The closing region between the fingers (``|x| < w/2``, ``z`` in the finger range) is where the
object goes; points there are not collisions. The contact line (``z = base_to_contact_m``)
lies 1.9 mm short of the finger tips.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.spatial import cKDTree

from byogg.errors import ConfigError, ShapeError

__all__ = [
    "ParallelJawGripper",
    "gripper_boxes",
    "points_in_boxes",
    "in_gripper_local",
    "count_collisions",
    "local_neighbourhoods",
]


@dataclass(frozen=True, slots=True, kw_only=True)
class ParallelJawGripper:
    """Dimensions of the box gripper model, in the gripper frame (metres).

    Attributes:
        base_to_contact_m: gripper base to the finger contact line along ``a`` (CGN: 0.1034).
        finger_base_z_m: z of the finger bases (CGN control points: 0.0584).
        finger_tip_z_m: z of the finger tips (CGN control points: 0.10527).
        max_width_m: largest opening between the fingers (Panda: 0.08).
        finger_width_m: finger size along ``a x b`` (pad width; Panda ~0.02).
        finger_thickness_m: finger size along ``b`` (Panda ~0.01 near the tip).
        palm_width_m: hand body size along ``b`` (Panda hand ~0.204).
        palm_depth_m: hand body size along ``a x b`` (Panda hand ~0.063).
        palm_base_z_m: z where the hand body starts (the base/flange, 0).
    """

    base_to_contact_m: float = 0.1034
    finger_base_z_m: float = 0.0584
    finger_tip_z_m: float = 0.10527
    max_width_m: float = 0.08
    finger_width_m: float = 0.02
    finger_thickness_m: float = 0.01
    palm_width_m: float = 0.204
    palm_depth_m: float = 0.063
    palm_base_z_m: float = 0.0

    def __post_init__(self) -> None:
        for name in ("max_width_m", "finger_width_m", "finger_thickness_m", "palm_width_m", "palm_depth_m"):
            val = getattr(self, name)
            if not (np.isfinite(val) and 0 < val < 1.0):
                raise ConfigError(f"gripper.{name}: expected in (0, 1) m, got {val!r}")
        if not (
            0
            <= self.palm_base_z_m
            < self.finger_base_z_m
            < self.base_to_contact_m
            <= self.finger_tip_z_m
            < 1.0
        ):
            raise ConfigError(
                "gripper: expected 0 <= palm_base_z_m < finger_base_z_m < base_to_contact_m <= finger_tip_z_m < 1 m, got "
                f"{self.palm_base_z_m}, {self.finger_base_z_m}, {self.base_to_contact_m}, {self.finger_tip_z_m}"
            )

    @property
    def finger_length_m(self) -> float:
        """Length of the fingers along ``a`` (finger base to tip)."""
        return self.finger_tip_z_m - self.finger_base_z_m

    @property
    def bounding_radius_m(self) -> float:
        """Radius of a sphere around :meth:`bounding_centre_z_m` holding every box (any width)."""
        half_x = max(self.palm_width_m / 2, self.max_width_m / 2 + self.finger_thickness_m)
        half_y = max(self.palm_depth_m, self.finger_width_m) / 2
        half_z = (self.finger_tip_z_m - self.palm_base_z_m) / 2
        return float(np.sqrt(half_x**2 + half_y**2 + half_z**2))

    @property
    def bounding_centre_z_m(self) -> float:
        """z (gripper frame, on the axis) of the centre of the bounding sphere."""
        return (self.finger_tip_z_m + self.palm_base_z_m) / 2


def gripper_boxes(gripper: ParallelJawGripper, widths_m: ArrayLike) -> NDArray[np.float64]:
    """The three collision boxes for each opening.

    Args:
        gripper: box dimensions.
        widths_m: (N,) openings between the fingers, metres.

    Returns:
        (N, 3, 2, 3) float64: for each grasp, boxes ``[finger at -x, finger at +x, palm]``, each as
        ``[min corner, max corner]`` in the gripper frame.
    """
    w = np.asarray(widths_m, dtype=np.float64).reshape(-1)
    n = w.shape[0]
    g = gripper
    t, fy = g.finger_thickness_m, g.finger_width_m / 2
    boxes = np.empty((n, 3, 2, 3))
    boxes[:, 0, 0] = np.stack([-w / 2 - t, np.full(n, -fy), np.full(n, g.finger_base_z_m)], axis=1)
    boxes[:, 0, 1] = np.stack([-w / 2, np.full(n, fy), np.full(n, g.finger_tip_z_m)], axis=1)
    boxes[:, 1, 0] = np.stack([w / 2, np.full(n, -fy), np.full(n, g.finger_base_z_m)], axis=1)
    boxes[:, 1, 1] = np.stack([w / 2 + t, np.full(n, fy), np.full(n, g.finger_tip_z_m)], axis=1)
    boxes[:, 2, 0] = (-g.palm_width_m / 2, -g.palm_depth_m / 2, g.palm_base_z_m)
    boxes[:, 2, 1] = (g.palm_width_m / 2, g.palm_depth_m / 2, g.finger_base_z_m)
    return boxes


def points_in_boxes(points_grasp_m: NDArray[np.floating], boxes: NDArray[np.floating]) -> NDArray[np.bool_]:
    """Which points lie inside any of the boxes (closed boxes).

    Args:
        points_grasp_m: (M, 3) points in the gripper frame, metres.
        boxes: (B, 2, 3) boxes as [min corner, max corner].

    Returns:
        (M,) bool.
    """
    p = points_grasp_m[:, None, :]
    inside = np.all((p >= boxes[None, :, 0, :]) & (p <= boxes[None, :, 1, :]), axis=2)
    return inside.any(axis=1)


def count_collisions(
    points_m: NDArray[np.floating],
    poses: NDArray[np.floating],
    widths_m: ArrayLike,
    gripper: ParallelJawGripper | None = None,
    *,
    tree: cKDTree | None = None,
    chunk: int = 32,
    weights: NDArray[np.floating] | None = None,
) -> NDArray[np.int64]:
    """Number of cloud points inside the finger and palm boxes of each grasp.

    Only points within the gripper's bounding sphere are tested (a kd-tree ball query), so
    the cost is proportional to the points near each gripper, not to the whole cloud.

    Args:
        points_m: (M, 3) cloud in the frame of the poses (camera frame), metres.
        poses: (N, 4, 4) gripper-base poses ``T_cam_grasp`` (see :meth:`byogg.types.GraspSet.poses`).
        widths_m: (N,) openings, metres.
        gripper: box dimensions (default Panda).
        tree: optional ``cKDTree(points_m)`` to reuse.
        chunk: grasps processed together (memory/speed trade-off only).
        weights: (M,) optional count each point stands for (e.g. the points of its voxel when
            ``points_m`` is a voxel subsample); the result is then the sum of the weights inside.

    Returns:
        (N,) int64 counts of points inside any box.

    Raises:
        ShapeError: on inconsistent shapes.
    """
    g = gripper if gripper is not None else ParallelJawGripper()
    pts = np.asarray(points_m, dtype=np.float64)
    T = np.asarray(poses, dtype=np.float64)
    w = np.asarray(widths_m, dtype=np.float64).reshape(-1)
    if pts.ndim != 2 or pts.shape[1] != 3:
        raise ShapeError(f"points_m: expected (M, 3), got {pts.shape}", expected="(M, 3)", actual=pts.shape)
    if T.ndim != 3 or T.shape[1:] != (4, 4) or w.shape[0] != T.shape[0]:
        raise ShapeError(
            f"poses/widths_m: expected (N, 4, 4) and (N,), got {T.shape} and {w.shape}",
            expected="(N, 4, 4), (N,)",
            actual=(T.shape, w.shape),
        )
    n = T.shape[0]
    if n == 0 or pts.shape[0] == 0:
        return np.zeros(n, dtype=np.int64)
    tree = tree if tree is not None else cKDTree(pts)
    centres = T[:, :3, 3] + g.bounding_centre_z_m * T[:, :3, 2]
    half_y = max(g.palm_depth_m, g.finger_width_m) / 2
    counts = np.zeros(n, dtype=np.int64)
    wts = None if weights is None else np.concatenate([np.asarray(weights, dtype=np.float64), [0.0]])
    for ids, local, real, index in local_neighbourhoods(
        pts, tree, centres, g.bounding_radius_m, T[:, :3, 3], T[:, :3, :3], chunk, with_index=True
    ):
        k, m, _ = local.shape
        # cheap slab test first: every box lies within |y| <= max(palm depth, finger width) / 2
        cand = np.flatnonzero(real & (np.abs(local[..., 1]) <= half_y))
        owner = cand // m
        inside = in_gripper_local(local.reshape(-1, 3)[cand], w[ids][owner], g)
        if wts is None:
            counts[ids] = np.bincount(owner[inside], minlength=k)
        else:
            counts[ids] = np.round(
                np.bincount(owner[inside], weights=wts[index.reshape(-1)[cand[inside]]], minlength=k)
            ).astype(np.int64)
    return counts


def local_neighbourhoods(
    points_m: NDArray[np.float64],
    tree: cKDTree,
    centres_m: NDArray[np.float64],
    radius_m: float,
    origins_m: NDArray[np.float64],
    rotations: NDArray[np.float64],
    chunk: int = 32,
    with_index: bool = False,
) -> Iterator[tuple[NDArray[np.int64], ...]]:
    """Points near each centre, in a local frame, in padded chunks.

    For item ``i`` the local coordinates are ``p @ R_i - o_i @ R_i``, i.e. ``R_i^T (p - o_i)`` when
    ``R_i`` is a rotation whose columns are the local axes, for the points ``p`` within
    ``radius_m`` of ``centres_m[i]``.

    Args:
        points_m: (M, 3) points.
        tree: ``cKDTree(points_m)``.
        centres_m: (N, 3) query centres.
        radius_m: query radius.
        origins_m: (N, 3) local origins.
        rotations: (N, 3, C) matrices applied on the right (C = 3 for a rotation).
        chunk: items processed together.
        with_index: also yield ``index (k, m)``, the point each local point is (M for padding).

    Yields:
        ``(ids (k,), local (k, m, 3), real (k, m) bool)``: the grasps of the chunk, the padded local
        points and which of them are real (padding lies far away); with ``with_index``, then ``index``.
    """
    n = centres_m.shape[0]
    if n == 0:
        return
    pairs = cKDTree(centres_m).sparse_distance_matrix(tree, radius_m, output_type="ndarray")
    owner = pairs["i"]
    order = group_order(owner, n)
    point = pairs["j"][order]
    lens = np.bincount(owner, minlength=n)
    first = np.concatenate([[0], np.cumsum(lens)[:-1]])
    # one row per axis: the gather and the shift run along the points, not over rows of 3
    padded_t = np.ascontiguousarray(np.vstack([points_m, np.full((1, 3), 1e6)]).T)  # (3, M + 1)
    by_size = np.argsort(lens, kind="stable")  # chunks of similar sizes pad little
    for c0 in range(0, n, chunk):
        ids = by_size[c0 : c0 + chunk]
        m = int(lens[ids].max())
        if m == 0:
            continue
        col = np.arange(m)[None, :]
        real = col < lens[ids][:, None]
        idx = np.where(
            real, point[np.minimum(first[ids][:, None] + col, max(point.size - 1, 0))], points_m.shape[0]
        )
        rel = np.take(padded_t, idx, axis=1) - origins_m[ids].T[:, :, None]  # (3, k, m)
        local = np.matmul(rel.transpose(1, 2, 0), rotations[ids])  # the same products as on (k, m, 3) rows
        if with_index:
            yield ids, local, real, idx
        else:
            yield ids, local, real


def group_order(keys: NDArray[np.int64], n: int) -> NDArray[np.int64]:
    """Stable order grouping ``keys`` in [0, n) (a radix sort when they fit in 16 bits)."""
    if n < 2**15:
        return np.argsort(keys.astype(np.int16), kind="stable")
    return np.argsort(keys, kind="stable")


def in_gripper_local(
    local_m: NDArray[np.floating], widths_m: NDArray[np.floating], gripper: ParallelJawGripper
) -> NDArray[np.bool_]:
    """Whether gripper-frame points lie in a finger or the palm box (closed boxes).

    Same boxes as :func:`gripper_boxes`, evaluated point by point without building them.

    Args:
        local_m: (P, 3) points in the gripper frame, metres.
        widths_m: (P,) opening of the gripper each point is tested against.
        gripper: box dimensions.

    Returns:
        (P,) bool.
    """
    g = gripper
    x, y, z = local_m[:, 0], local_m[:, 1], local_m[:, 2]
    ax, ay = np.abs(x), np.abs(y)
    half = 0.5 * widths_m
    finger = (ay <= g.finger_width_m / 2) & (z >= g.finger_base_z_m) & (z <= g.finger_tip_z_m)
    finger &= (ax >= half) & (ax <= half + g.finger_thickness_m)
    palm = (
        (ax <= g.palm_width_m / 2)
        & (ay <= g.palm_depth_m / 2)
        & (z >= g.palm_base_z_m)
        & (z <= g.finger_base_z_m)
    )
    return finger | palm
