"""The configuration of the ``antipodal`` generator: one flat dataclass, checked by rules.

The fields stay flat (no nested tables) so that ``GRASP.make_config("antipodal", params)``, the
``[grasps] params = {...}`` of a run's TOML and ``byogg list grasps --params`` name every field
as it is. The checks are tables (integers, numbers in a range, bools) plus a rule for each
field of its own shape (approaches, depth steps, hand envelope, gripper, workers).
"""

from __future__ import annotations

import math
import numbers
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field, fields
from typing import Any

from byogg.grasp.gripper import ParallelJawGripper
from byogg.validate import check_bool, check_int, check_one_of, check_range, fail

__all__ = ["APPROACH_KINDS", "AntipodalConfig"]

APPROACH_KINDS = ("ray", "normal", "top", "between", "side", "side_tilted")

_WHAT = "grasps.antipodal."  # prefix of the field names in error messages

# integers: (field, smallest value)
_INTEGERS: tuple[tuple[str, int], ...] = (
    ("n_seeds", 1),
    ("n_baseline_angles", 1),
    ("normal_neighbors", 3),
    ("contour_bins", 2),
    ("count_reference", 1),
    ("max_grasps", 1),
    ("max_exact_checks", 1),
    ("min_seeds_per_object", 1),
    ("min_cluster_points", 1),
    ("min_points_between_jaws", 0),
    ("collision_tolerance_points", 0),
    ("max_farthest_points", 0),
    ("table_ransac_iterations", 0),
    ("max_environment_planes", 0),
    ("min_cloud_points", 3),
)

# numbers in a range: (field, lo, hi, lo open); hi is always closed
_RANGES: tuple[tuple[str, float, float, bool], ...] = (
    ("friction_coef", 0.0, 10.0, True),
    ("side_tilt_rad", 0.0, math.pi / 2, False),
    ("side_fan_step_rad", 0.0, math.pi / 4, False),
    ("cluster_link_m", 0.0, 0.1, True),
    ("view_edge_margin", 0.0, 1.0, False),
    ("max_observed_contact_m", 0.0, 0.1, True),
    ("voxel_m", 0.0, 0.05, True),
    ("coarse_sweep_voxel_m", 0.0, 0.05, True),
    ("extra_opening_m", 0.0, 0.05, False),
    ("min_clearance_m", 0.0, 0.02, False),
    ("bin_m", 0.0, 0.01, True),
    ("finger_extension_m", 0.0, 0.2, False),
    ("near_contact_m", 0.0, 0.05, True),
    ("max_contact_offset_m", 0.0, 0.1, True),
    ("palm_sweep_depth_m", 0.0, 0.1, False),
    ("inferred_contact_weight", 0.0, 1.0, False),
    ("inferred_face_max_angle_rad", 0.0, math.pi / 2, False),
    ("inferred_view_max_angle_rad", 0.0, math.pi / 2, False),
    ("inferred_flatness_max_angle_rad", 0.0, math.pi, False),
    ("contact_band_width_m", 0.0, 0.05, True),
    ("contact_band_min_depth_m", 0.0, 0.1, False),
    ("contact_band_noise_factor", 0.0, 100.0, False),
    ("max_approach_angle_rad", 0.0, math.pi / 2, True),
    ("max_contact_curvature", 0.0, 1.0, False),
    ("table_inlier_m", 0.0, 0.2, True),
    ("table_clearance_m", 0.0, 0.2, False),
    ("plane_voxel_m", 0.0, 0.05, True),
    ("table_min_area_m2", 0.0, 100.0, False),
    ("table_min_extent_m", 0.0, 10.0, False),
    ("support_band_m", 0.0, 0.5, True),
    ("footprint_margin_m", 0.0, 1.0, False),
    ("environment_min_area_m2", 0.0, 100.0, False),
    ("environment_min_extent_m", 0.0, 10.0, False),
    ("depth_reference_m", 0.0, 0.2, True),
    ("first_score_threshold", 0.0, 1.0, False),
    ("second_score_threshold", 0.0, 1.0, False),
    ("coarse_collision_voxel_m", 0.0, 0.1, True),
    ("exact_collision_voxel_m", 0.0, 0.1, True),
)

_BOOLS = ("symmetric_completion", "require_verified_contact")


@dataclass(frozen=True, slots=True, kw_only=True)
class AntipodalConfig:
    """Parameters of the ``antipodal`` generator (metres, radians).

    Attributes:
        friction_coef: Coulomb friction coefficient; the friction cone half-angle is
            ``atan(friction_coef)`` (0.4 -> 21.8 deg).
        approaches: approach directions tried at each seed, among :data:`APPROACH_KINDS`:
            ``"ray"`` (the viewing ray through the seed), ``"top"`` (top-down, against the
            support plane's normal; skipped without a plane), ``"between"`` (halfway between the
            ray and top-down, or the ray and ``-n`` without a plane), ``"normal"`` (into the
            surface, ``-n``; not in the default set: it adds 33 % of the work for few grasps the
            others miss), ``"side"`` (horizontal, along the horizontal major axis of the seed's
            object, from the camera's side: closing across an elongated section such as a
            mustard bottle's depth; needs a support plane), ``"side_tilted"`` (the same, tilted
            down by ``side_tilt_rad``). The side approaches' baselines fan out around the
            object's minor axis in steps of ``side_fan_step_rad`` instead of spreading evenly.
        side_tilt_rad: downward tilt of the ``"side_tilted"`` approach.
        side_fan_step_rad: angular step of the side approaches' baselines.
        n_seeds: seed points spread over the objects (farthest-point sampling in each object,
            shares in proportion to the square root of its size).
        min_seeds_per_object: fewest seeds on each object (cluster) ...
        cluster_link_m: ... where objects are the clusters of object points closer than this ...
        min_cluster_points: ... with at least this many sweep voxels (smaller ones are obstacles only).
        symmetric_completion: complete the hidden back of each object by its symmetry about a
            vertical axis (:func:`byogg.grasp.surface.symmetric_completion`; needs a support
            plane); completed points are contacts and obstacles, never seeds, and those the
            camera has seen through are dropped.
        view_edge_margin: slices of an object whose silhouette lies within this margin (in
            normalised image coordinates ``x/z``, ``y/z``; 0.01 ~ 6 px at 610 px focal length) of
            the field of view's edge are cut by the image border and not completed.
        max_observed_contact_m: at least one contact of a grasp lies within this distance of an
            observed point (the other one may be on completed geometry), and both lie inside the
            field of view.
        n_baseline_angles: baseline directions per approach, evenly spaced over 180 deg with a
            random phase (plus one along the seed's projected normal).
        depth_steps_m: contact-line depths tried beyond each seed, along the approach, in
            [0, finger length]; the coarse pass works on a 5 mm grid along ``a``.
        voxel_m: voxel of the object points used by the sweep.
        coarse_sweep_voxel_m: voxel of the subsample (plus the seeds) the coarse pass sweeps every
            frame with; the exact pass then sweeps only the frames it keeps, at their depth.
        normal_neighbors: neighbours (k) of the PCA normals.
        extra_opening_m: added to the squeezed width (CGN's extra opening), clipped at the max width.
        min_clearance_m: smallest gap left on each side of the object when the opening is clipped.
        bin_m: bin size of the sweep along the baseline.
        finger_extension_m: virtual extension of the fingers past their tips, tested against
            object points (rejects fingertips on a widening slope).
        near_contact_m: points within this distance (along ``b``) of a jaw's extreme are the
            contact's points (its normals, how far it reaches toward the tips).
        max_contact_offset_m: how far (along ``a``) the points of a verified contact may stop
            short of the contact line (the fingers would otherwise reach past a rounded object).
        palm_sweep_depth_m: depth of the front of the palm checked in the sweep itself (the whole
            palm is checked afterwards); lets a shallower depth win when the object would hit it.
        contour_bins: bins across the pad width for the silhouette (tilt, vertex) at each jaw;
            twice as many on the dense cloud of the exact check.
        min_points_between_jaws: fewest object points (sweep voxels) in the closing region.
        inferred_contact_weight: score factor of an inferred contact (0 forbids them).
        require_verified_contact: reject grasps whose two contacts are both inferred.
        inferred_face_max_angle_rad: an inferred contact is the edge of a visible face whose
            normal is within this angle of ``-a`` (a face the gripper approaches head-on) ...
        inferred_view_max_angle_rad: ... and within this angle of the direction to the camera
            (not the grazing visibility boundary of a rounded object) ...
        inferred_flatness_max_angle_rad: ... and flat up to the edge: the mean normals at the edge
            and 1-2 cm inside the face differ by at most this angle.
        contact_band_width_m: a contact is also verified when the points within this distance
            (along ``b``) of its extreme (their plane not tilted across the pad) ...
        contact_band_min_depth_m: ... span at least this depth along ``a`` (the surface is tangent
            to the approach there: a smooth silhouette, a side face seen nearly edge-on; a box
            edge seen at an angle is not) ...
        contact_band_noise_factor: ... and at least this many times the depth noise (the robust
            spread of the table points about their plane; noise spreads points along the rays).
        max_approach_angle_rad: largest angle between the approach and the viewing ray to the
            grasp centre (approach from the camera side).
        max_contact_curvature: a contact's normals count only where the mean surface variation
            (PCA, ``l0 / (l0 + l1 + l2)``) of its points is at most this (not on an edge).
        collision_tolerance_points: cloud points tolerated inside the gripper boxes.
        table_inlier_m: RANSAC inlier threshold of the support plane; the gripper boxes must stay
            this far above it (and table inliers are then left out of the point collision checks).
        hand_envelope_m: ``(half_x, half_y, z_from, z_to)``: the box that holds the hand which will
            execute the grasp, open, in the grasp frame centred on the grasp centre (``x = b``,
            ``y = a x b``, ``z = a``; ``|x| <= half_x``, ``|y| <= half_y``, ``z_from <= z <= z_to``),
            checked against the support plane only (``table_inlier_m``), as the gripper boxes are. Empty
            (the default): the gripper boxes alone. A prosthetic hand's open fingers fan out far wider
            than a gripper's jaws: with its envelope, grasps whose closing axis tilts enough to put them
            into the table are left out. Symmetric in ``x``: either side may be the fingers'.
        table_clearance_m: points closer than this to the plane (or beyond it) are not contacts.
        table_ransac_iterations: RANSAC hypotheses per plane (0: no support plane).
        plane_voxel_m: voxel of the subsample the planes are looked for in (even density, fast).
        max_environment_planes: planes looked for besides the support (walls, shelves, a counter's
            splash-back); with the support, ``1 + max_environment_planes`` planes are fitted in turn.
        table_min_area_m2: a plane is a support candidate when its footprint (the connected
            patches of its inliers on 2 cm cells, the largest and those of a comparable size: the
            objects standing on a table split it) covers at least this area ...
        table_min_extent_m: ... and its largest patch spreads over at least this length. Among
            the candidates the support is the one objects stand on: largest ``footprint area x
            (1 + band points / 5) x (1 + max(0, -n_y))``, where the band points are subsample
            points between ``table_clearance_m`` and ``support_band_m`` above it, over its
            footprint (an object's face or a wall has none or few), and ``n_y`` the image-vertical
            component of its normal (a table below a camera held upright points up, ``n_y < 0``).
        support_band_m: height of that band.
        footprint_margin_m: object points must project (along the support normal) into the convex
            hull of the support's patch grown by this margin: points beyond the table's edges
            (walls, the floor, the room) are never contacts, only obstacles.
        environment_min_area_m2: another plane is environment (obstacle, never contacts) when its
            patch covers at least this area ...
        environment_min_extent_m: ... and spreads over at least this length (an object's face
            never does); only the points over its patch (grown by one cell) are taken out.
        depth_reference_m: object depth inside the closing region giving full depth quality.
        count_reference: points (sweep voxels) between the jaws giving full count quality.
        max_farthest_points: grasps picked by farthest-point sampling (CGN: 150).
        max_grasps: most grasps returned (CGN: 200).
        first_score_threshold: score needed for the farthest-point pick (CGN: 0.23).
        second_score_threshold: score needed for the fill by score (CGN: 0.19).
        coarse_collision_voxel_m: voxel of the obstacle subset every candidate is checked against.
        exact_collision_voxel_m: voxel of the obstacle subset the best candidates' jaws are placed
            and checked against (finer than the cloud's spacing at usual distances; it bounds the
            work on close-up clouds).
        max_exact_checks: candidates (the best, spread out) whose jaws are re-placed and checked
            against the dense obstacle subset.
        min_cloud_points: clouds with fewer points (or object points) give no grasps.
        workers: threads for kd-tree queries (-1 = all cores; results do not depend on it).
        gripper: box model of the gripper (Panda dimensions; a mapping of its fields is accepted).
    """

    friction_coef: float = 0.4
    approaches: tuple[str, ...] = ("ray", "top", "between", "side", "side_tilted")
    side_tilt_rad: float = math.radians(40.0)
    side_fan_step_rad: float = math.radians(5.0)
    n_seeds: int = 128
    min_seeds_per_object: int = 24
    cluster_link_m: float = 0.01
    min_cluster_points: int = 8
    symmetric_completion: bool = True
    view_edge_margin: float = 0.01
    max_observed_contact_m: float = 0.008
    n_baseline_angles: int = 6
    depth_steps_m: tuple[float, ...] = (0.0, 0.01, 0.02, 0.03, 0.04)
    voxel_m: float = 0.005
    coarse_sweep_voxel_m: float = 0.01
    normal_neighbors: int = 16
    extra_opening_m: float = 0.005
    min_clearance_m: float = 0.001
    bin_m: float = 0.002
    finger_extension_m: float = 0.02
    near_contact_m: float = 0.0025
    max_contact_offset_m: float = 0.012
    palm_sweep_depth_m: float = 0.02
    contour_bins: int = 4
    min_points_between_jaws: int = 8
    inferred_contact_weight: float = 0.5
    require_verified_contact: bool = True
    inferred_face_max_angle_rad: float = math.radians(30.0)
    inferred_view_max_angle_rad: float = math.radians(60.0)
    inferred_flatness_max_angle_rad: float = math.radians(10.0)
    contact_band_width_m: float = 0.005
    contact_band_min_depth_m: float = 0.01
    contact_band_noise_factor: float = 5.0
    max_approach_angle_rad: float = math.radians(80.0)
    max_contact_curvature: float = 0.04
    collision_tolerance_points: int = 2
    table_inlier_m: float = 0.01
    hand_envelope_m: tuple[float, ...] = ()
    table_clearance_m: float = 0.01
    table_ransac_iterations: int = 128
    plane_voxel_m: float = 0.01
    max_environment_planes: int = 2
    table_min_area_m2: float = 0.015
    table_min_extent_m: float = 0.15
    support_band_m: float = 0.06
    footprint_margin_m: float = 0.05
    environment_min_area_m2: float = 0.05
    environment_min_extent_m: float = 0.3
    depth_reference_m: float = 0.02
    count_reference: int = 20
    max_farthest_points: int = 150
    max_grasps: int = 200
    first_score_threshold: float = 0.25
    second_score_threshold: float = 0.15
    coarse_collision_voxel_m: float = 0.008
    exact_collision_voxel_m: float = 0.002
    max_exact_checks: int = 300
    min_cloud_points: int = 50
    workers: int = 1
    gripper: ParallelJawGripper = field(default_factory=ParallelJawGripper)

    def __post_init__(self) -> None:
        object.__setattr__(self, "gripper", _gripper(self.gripper))
        object.__setattr__(self, "approaches", _approaches(self.approaches))
        flen = self.gripper.base_to_contact_m - self.gripper.finger_base_z_m
        object.__setattr__(self, "depth_steps_m", _depth_steps(self.depth_steps_m, flen))
        object.__setattr__(self, "hand_envelope_m", _envelope(self.hand_envelope_m))
        for name, lo in _INTEGERS:
            check_int(_WHAT + name, getattr(self, name), min_value=lo)
        for name, lo, hi, lo_open in _RANGES:
            check_range(_WHAT + name, getattr(self, name), lo, hi, lo_open=lo_open)
        for name in _BOOLS:
            check_bool(_WHAT + name, getattr(self, name))
        w = self.workers
        if not (isinstance(w, numbers.Integral) and not isinstance(w, bool) and (w == -1 or w >= 1)):
            fail(_WHAT + "workers", "-1 or an integer >= 1", w)
        if self.max_farthest_points > self.max_grasps:
            fail(_WHAT + "max_farthest_points", f"<= max_grasps={self.max_grasps}", self.max_farthest_points)

    @property
    def friction_half_angle_rad(self) -> float:
        """Half-angle of the friction cone, ``atan(friction_coef)``."""
        return math.atan(self.friction_coef)


def _gripper(value: Any) -> ParallelJawGripper:
    """The gripper, from a :class:`ParallelJawGripper` or a mapping of its fields."""
    if isinstance(value, Mapping):
        names = {f.name for f in fields(ParallelJawGripper)}
        unknown = sorted(set(value) - names)
        if unknown:
            fail(_WHAT + "gripper", f"only the fields {sorted(names)}", unknown)
        value = ParallelJawGripper(**value)
    if not isinstance(value, ParallelJawGripper):
        fail(_WHAT + "gripper", "a ParallelJawGripper or a mapping of its fields", value)
    return value


def _approaches(value: Any) -> tuple[str, ...]:
    """Distinct approach kinds among :data:`APPROACH_KINDS`, as a tuple."""
    kinds = tuple(value) if isinstance(value, Iterable) and not isinstance(value, str) else ()
    if not kinds or len(set(kinds)) != len(kinds):
        fail(_WHAT + "approaches", f"distinct values among {APPROACH_KINDS}", value)
    for k in kinds:
        check_one_of(_WHAT + "approaches", k, APPROACH_KINDS)
    return kinds


def _is_number(v: Any) -> bool:
    return isinstance(v, numbers.Real) and not isinstance(v, bool) and math.isfinite(v)


def _depth_steps(value: Any, finger_length_m: float) -> tuple[float, ...]:
    """Increasing distinct depths in ``[0, finger_length_m]``, as a tuple of floats."""
    steps = tuple(value) if isinstance(value, Iterable) and not isinstance(value, str) else ()
    if not steps or not all(_is_number(d) and 0.0 <= d <= finger_length_m for d in steps):
        fail(
            _WHAT + "depth_steps_m",
            f"a non-empty tuple of depths in [0, {finger_length_m:.4f}] m (finger length behind the contact line)",
            value,
        )
    steps = tuple(float(d) for d in steps)
    if list(steps) != sorted(set(steps)):
        fail(_WHAT + "depth_steps_m", "increasing distinct values", value)
    return steps


def _envelope(value: Any) -> tuple[float, ...]:
    """``()`` or ``(half_x > 0, half_y > 0, z_from < z_to)`` in metres, each ``|v| < 1``, as floats."""
    env = tuple(value) if isinstance(value, Iterable) and not isinstance(value, str) else (None,)
    if env and not (
        len(env) == 4
        and all(_is_number(v) and abs(v) < 1.0 for v in env)
        and env[0] > 0
        and env[1] > 0
        and env[2] < env[3]
    ):
        fail(_WHAT + "hand_envelope_m", "() or (half_x > 0, half_y > 0, z_from < z_to) in metres, each |v| < 1", value)
    return tuple(float(v) for v in env)
