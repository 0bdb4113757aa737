"""``antipodal``: an analytic parallel-jaw grasp generator (no learned weights).

Returns grasps in the Contact-GraspNet representation (DESIGN.md §2, reference §4.2-4.4), so
it is a drop-in replacement for the learned generator and the default of every user without
a GPU.

CONVENTIONS: the cloud is in the camera frame (OpenCV: x right, y down, z forward), the
camera centre at the origin, metres, radians. A grasp is ``(c, a, b, w, score)``: ``a``
approach (gripper base -> object), ``b`` baseline (closing direction, ``a . b = 0``), ``w``
opening, ``c`` the contact point of the first jaw, the one on the observed surface (the far
jaw may close on a completed, hidden back); ``b`` points from ``c`` across the object to the other jaw, so the jaws are centred on ``c + (w/2) b`` and the gripper base is at
``c + (w/2) b - 0.1034 a`` (``T`` columns ``[b, a x b, a]``). Here ``c`` is placed on the
contact line at the inner face of the first jaw, ``(w - object width) / 2`` (2.5 mm with the
default extra opening) outside the surface, so that the pose centres the jaws on the object
(Contact-GraspNet puts ``c`` on the surface and opens 5 mm more on the far side).

Method (single view, approach from the camera side)
---------------------------------------------------
1. **Scene.** Planes are found in turn by RANSAC on a ``plane_voxel_m`` subsample
   (:func:`~byogg.grasp.surface.find_planes`), each with the connected patches of its inliers on
   a 2 cm grid. The *support* (table) is the large plane objects stand on: among the planes
   whose patches cover at least ``table_min_area_m2`` and spread over ``table_min_extent_m``,
   the one with the largest ``area x (1 + band points / 5)``, counting the points 1-6 cm above
   it over its footprint (an
   object's face, however many points a near camera puts on it, is small; a wall has nothing
   standing on it). Points within ``table_clearance_m`` of it or beyond it are never contacts;
   neither are points outside its *footprint* (the convex hull of its patches grown by
   ``footprint_margin_m``): walls, the floor, the room beyond the table edges, however few points
   the softmax(1/d) sampling leaves on them; nor points on another large plane's patch (a wall
   behind the table). The gripper must stay ``table_inlier_m`` above the support (checked
   analytically on the box corners, so the table hidden behind an object is not entered either).
   The robust spread of the table points about the plane estimates the depth noise.
2. **Objects.** Object points are voxel-subsampled (``voxel_m``) and clustered
   (``cluster_link_m``); their normals come from PCA over the k nearest points of the whole
   cloud (``scipy.spatial.cKDTree``), oriented toward the camera (outward on visible surfaces).
3. **Completion.** The camera never sees an object's back, yet the far jaw closes on it: each
   object's hidden back is completed by its symmetry under a half turn about a vertical axis
   (:func:`~byogg.grasp.surface.symmetric_completion`: bottles, cans, balls, boxes, a mug's
   body), the axis found from the silhouettes of its horizontal slices (or a circle fitted to a
   round slice). Slices that are hollow or broken (a mug's opening, a handle), cut by the image
   border, or bounded by a nearer object (an occlusion boundary is no silhouette) are not
   completed, nor are completed points the camera saw through. Completed points are contacts
   and obstacles, never seeds.
4. **Candidate frames.** ``n_seeds`` seeds are spread over the objects' observed points, at least
   ``min_seeds_per_object`` per object and otherwise in proportion to the square root of its
   size (farthest-point sampling in each). At each seed ``s``: approaches ``a`` from the camera
   side (``approaches``: the viewing ray through ``s``, top-down ``-n_table``, halfway between
   them, and along the object's horizontal major axis, level and tilted down, to close across an
   elongated section), baselines ``b`` at ``n_baseline_angles`` angles about ``a`` (random
   phase; around the minor axis for the side approaches) plus the one along the projected
   surface normal, and contact lines ``s + delta a`` for ``delta`` in ``depth_steps_m``.
5. **Jaw sweep.** In a frame, the object points of the finger slab (``|(a x b) . p| <=`` half the
   finger width, finger depth range) are binned along ``b``; the run of occupied bins around
   the seed, bounded on both sides by a gap a finger fits in, is what the jaws squeeze. Its
   extremes are the contacts; the opening is the run width plus ``extra_opening_m`` (CGN's
   +0.005), clipped at the maximum width; runs wider than the gripper are rejected (no grasp
   across an object wider than 8 cm). Object points must not lie where the fingers go, nor
   within ``finger_extension_m`` past the tips (the object would keep widening there: the
   fingertips would sit on a slope), nor in the first ``palm_sweep_depth_m`` of the palm. A
   coarse pass on an occupancy grid of a ``coarse_sweep_voxel_m`` subsample picks, per (seed,
   orientation), the depth worth the exact evaluation (a bounded run whose end points reach
   the contact line, clear of the table); only those frames are swept at full resolution.
   A seed's frames see its own object only (the others are obstacles, checked afterwards).
6. **Antipodality** (friction cone of half-angle ``atan(friction_coef)``, 21.8 deg for 0.4).
   A contact is verified if the mean normal of its points is within the cone and faces that jaw
   (not on an edge: ``max_contact_curvature``), or if its points run along ``a`` for at least
   ``contact_band_min_depth_m`` (a band: the surface is tangent to the approach there, as at a
   smooth silhouette, where PCA normals are biased toward the camera) without tilting across
   the pad. Otherwise it may be *inferred*: the edge of a flat face that the gripper approaches
   head-on and the camera sees well, whose hidden side face is assumed to continue along ``a``
   (a box seen from one side), provided the verified contact shows that the object extends
   that deep. At least one contact must be verified; a verified contact's points must reach
   within ``max_contact_offset_m`` of the contact line. At each jaw the silhouette of the
   squeezed points across the pad (the extreme along ``b`` in ``contour_bins`` bins) must lie in
   the cone: no tilt, no vertex (a box squeezed along its diagonal).
7. **Plausibility.** The contact point is the observed contact (the jaws are swapped where the
   far one is nearer to the cloud, as Contact-GraspNet's contacts lie on it); a grasp needs one
   contact within ``max_observed_contact_m`` of an observed point, both inside the field of view,
   and the middle of its closing region where the camera did not see through.
8. **Collisions.** The box gripper of :mod:`byogg.grasp.gripper` (two fingers and the palm) is
   checked for every candidate against one obstacle point per ``coarse_collision_voxel_m``
   voxel (completed backs included); then the jaws of the best ``max_exact_checks`` (spread out)
   are re-placed against one obstacle point per ``exact_collision_voxel_m`` voxel, their pads
   checked for vertices and tilts on that denser cloud, and the gripper checked against every
   such point above the table (each counting for the points of its voxel), with a tolerance of
   ``collision_tolerance_points`` points.
9. **Score** in [0, 1]: antipodal quality of both contacts (normal angles relative to the cone,
   verified vs inferred, offset from the contact line) x (how deep the object reaches into the
   closing region, how much of each pad is supported, how many points are between the jaws) x
   agreement of the approach with the viewing ray.
10. **Selection** as Contact-GraspNet's ``select_grasps``: up to ``max_farthest_points`` by
    farthest-point sampling over contact positions among grasps with score >=
    ``first_score_threshold``, then filled by score (>= ``second_score_threshold``) up to
    ``max_grasps``.

Everything random (seeds, RANSAC, angle offsets) comes from the ``rng`` passed to
:meth:`AntipodalGraspGenerator.generate`; the result is deterministic given it. At the default
operating point a 640x480 frame's 20 000-point cloud takes about 0.2 s on 2 CPU cores.

Limitations: one view. The hidden back of an object is a hypothesis: objects without the
half-turn symmetry (a mug's handle side, a spray bottle's head, a banana) are completed only
where their slices look symmetric, or not at all, and a box seen face-on shows no depth (its
faces are then inferred from visible edges). Thin objects lying flat (< ``table_clearance_m``
tall) are taken as table; objects beyond the support's footprint (or in a scene without a
support) are only obstacles. The collision model is three boxes with the Panda hand's 20 cm
palm (configurable through ``gripper``); a hand that will execute the grasps and is larger than the
gripper when open (a prosthesis' fanned fingers) can be kept off the table with ``hand_envelope_m``.
Flying pixels at depth discontinuities count as obstacles beyond the tolerance.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass, field, fields

import numpy as np
from numpy.typing import NDArray
from scipy.spatial import cKDTree

from byogg.errors import ConfigError
from byogg.grasp.base import GRASP
from byogg.grasp.gripper import (
    ParallelJawGripper,
    count_collisions,
    gripper_boxes,
    group_order,
    local_neighbourhoods,
)
from byogg.grasp.surface import (
    DepthBuffer,
    SupportPlane,
    connected_components,
    estimate_normals,
    farthest_point_indices,
    field_of_view,
    find_planes,
    near_view_edge,
    symmetric_completion,
    voxel_groups,
    voxel_representatives,
    warm_imports,
)
from byogg.types import GraspConvention, GraspSet, PointCloud

__all__ = ["AntipodalConfig", "AntipodalGraspGenerator", "select_grasps", "APPROACH_KINDS"]

APPROACH_KINDS = ("ray", "normal", "top", "between", "side", "side_tilted")

log = logging.getLogger(__name__)

REFINE_ITERATIONS = 1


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
        if isinstance(self.gripper, dict):
            names = {f.name for f in fields(ParallelJawGripper)}
            unknown = sorted(set(self.gripper) - names)
            if unknown:
                raise ConfigError(
                    f"grasps.antipodal.gripper: unknown field(s) {unknown}; valid: {sorted(names)}"
                )
            object.__setattr__(self, "gripper", ParallelJawGripper(**self.gripper))
        if not isinstance(self.gripper, ParallelJawGripper):
            raise ConfigError(
                f"grasps.antipodal.gripper: expected a ParallelJawGripper or a mapping, got {self.gripper!r}"
            )
        object.__setattr__(self, "depth_steps_m", tuple(float(d) for d in self.depth_steps_m))
        object.__setattr__(self, "approaches", tuple(self.approaches))
        if (
            not self.approaches
            or any(k not in APPROACH_KINDS for k in self.approaches)
            or len(set(self.approaches)) != len(self.approaches)
        ):
            raise ConfigError(
                f"grasps.antipodal.approaches: expected distinct values among {APPROACH_KINDS}, got {self.approaches!r}"
            )

        def bad(name: str, expected: str) -> ConfigError:
            return ConfigError(f"grasps.antipodal.{name}: expected {expected}, got {getattr(self, name)!r}")

        def check_int(name: str, lo: int) -> None:
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < lo:
                raise bad(name, f"an integer >= {lo}")

        def check_range(name: str, lo: float, hi: float, lo_open: bool = False) -> None:
            v = getattr(self, name)
            ok = isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)
            ok = ok and (v > lo if lo_open else v >= lo) and v <= hi
            if not ok:
                raise bad(name, f"a number in {'(' if lo_open else '['}{lo}, {hi}]")

        check_range("friction_coef", 0.0, 10.0, lo_open=True)
        for name in (
            "n_seeds",
            "n_baseline_angles",
            "normal_neighbors",
            "contour_bins",
            "count_reference",
            "max_grasps",
            "max_exact_checks",
        ):
            check_int(name, 1)
        for name in (
            "min_points_between_jaws",
            "collision_tolerance_points",
            "max_farthest_points",
            "table_ransac_iterations",
            "max_environment_planes",
        ):
            check_int(name, 0)
        check_int("min_cloud_points", 3)
        if self.normal_neighbors < 3:
            raise bad("normal_neighbors", "an integer >= 3")
        if self.contour_bins < 2:
            raise bad("contour_bins", "an integer >= 2")
        if not isinstance(self.workers, (int, np.integer)) or self.workers == 0 or self.workers < -1:
            raise bad("workers", "-1 or an integer >= 1")
        flen = self.gripper.base_to_contact_m - self.gripper.finger_base_z_m
        if not self.depth_steps_m or any(not (0.0 <= d <= flen) for d in self.depth_steps_m):
            raise bad(
                "depth_steps_m",
                f"a non-empty tuple of depths in [0, {flen:.4f}] m (finger length behind the contact line)",
            )
        if list(self.depth_steps_m) != sorted(set(self.depth_steps_m)):
            raise bad("depth_steps_m", "increasing distinct values")
        check_range("voxel_m", 0.0, 0.05, lo_open=True)
        check_range("coarse_sweep_voxel_m", 0.0, 0.05, lo_open=True)
        check_range("side_tilt_rad", 0.0, math.pi / 2)
        check_range("side_fan_step_rad", 0.0, math.pi / 4)
        check_range("cluster_link_m", 0.0, 0.1, lo_open=True)
        check_range("view_edge_margin", 0.0, 1.0)
        check_range("max_observed_contact_m", 0.0, 0.1, lo_open=True)
        check_int("min_seeds_per_object", 1)
        check_int("min_cluster_points", 1)
        if not isinstance(self.symmetric_completion, bool):
            raise bad("symmetric_completion", "a bool")
        check_range("extra_opening_m", 0.0, 0.05)
        check_range("min_clearance_m", 0.0, 0.02)
        check_range("bin_m", 0.0, 0.01, lo_open=True)
        check_range("finger_extension_m", 0.0, 0.2)
        check_range("near_contact_m", 0.0, 0.05, lo_open=True)
        check_range("max_contact_offset_m", 0.0, 0.1, lo_open=True)
        check_range("palm_sweep_depth_m", 0.0, 0.1)
        check_range("inferred_contact_weight", 0.0, 1.0)
        check_range("max_approach_angle_rad", 0.0, math.pi / 2, lo_open=True)
        check_range("max_contact_curvature", 0.0, 1.0)
        check_range("inferred_face_max_angle_rad", 0.0, math.pi / 2)
        check_range("inferred_view_max_angle_rad", 0.0, math.pi / 2)
        check_range("inferred_flatness_max_angle_rad", 0.0, math.pi)
        check_range("contact_band_width_m", 0.0, 0.05, lo_open=True)
        check_range("contact_band_min_depth_m", 0.0, 0.1)
        check_range("contact_band_noise_factor", 0.0, 100.0)
        check_range("table_inlier_m", 0.0, 0.2, lo_open=True)
        env = tuple(self.hand_envelope_m)
        if env and not (
            len(env) == 4
            and all(isinstance(v, (int, float)) and math.isfinite(v) and abs(v) < 1.0 for v in env)
            and env[0] > 0
            and env[1] > 0
            and env[2] < env[3]
        ):
            raise bad(
                "hand_envelope_m", "() or (half_x > 0, half_y > 0, z_from < z_to) in metres, each |v| < 1"
            )
        object.__setattr__(self, "hand_envelope_m", tuple(float(v) for v in env))
        check_range("table_clearance_m", 0.0, 0.2)
        check_range("plane_voxel_m", 0.0, 0.05, lo_open=True)
        check_range("table_min_area_m2", 0.0, 100.0)
        check_range("table_min_extent_m", 0.0, 10.0)
        check_range("support_band_m", 0.0, 0.5, lo_open=True)
        check_range("footprint_margin_m", 0.0, 1.0)
        check_range("environment_min_area_m2", 0.0, 100.0)
        check_range("environment_min_extent_m", 0.0, 10.0)
        check_range("depth_reference_m", 0.0, 0.2, lo_open=True)
        check_range("coarse_collision_voxel_m", 0.0, 0.1, lo_open=True)
        check_range("exact_collision_voxel_m", 0.0, 0.1, lo_open=True)
        check_range("first_score_threshold", 0.0, 1.0)
        check_range("second_score_threshold", 0.0, 1.0)
        if not isinstance(self.require_verified_contact, bool):
            raise bad("require_verified_contact", "a bool")
        if self.max_farthest_points > self.max_grasps:
            raise bad("max_farthest_points", f"<= max_grasps={self.max_grasps}")

    @property
    def friction_half_angle_rad(self) -> float:
        """Half-angle of the friction cone, ``atan(friction_coef)``."""
        return math.atan(self.friction_coef)


def select_grasps(
    contacts_m: NDArray[np.floating],
    scores: NDArray[np.floating],
    *,
    max_farthest_points: int,
    max_grasps: int,
    first_threshold: float,
    second_threshold: float,
) -> NDArray[np.int64]:
    """Contact-GraspNet's ``select_grasps``: spread first, then fill by score.

    Among grasps with ``score >= first_threshold`` pick up to ``max_farthest_points`` by
    farthest-point sampling over contact positions (starting from the best one), then add the
    highest-scoring remaining grasps with ``score >= second_threshold`` up to ``max_grasps``.

    Args:
        contacts_m: (N, 3) contact points.
        scores: (N,) scores.
        max_farthest_points: size of the farthest-point pick.
        max_grasps: total size.
        first_threshold: score threshold of the farthest-point pick.
        second_threshold: score threshold of the fill.

    Returns:
        (K,) distinct int64 indices, farthest-point picks first, then by decreasing score.
    """
    scores = np.asarray(scores, dtype=np.float64)
    first = np.flatnonzero(scores >= first_threshold)
    chosen: list[int] = []
    if first.size and max_farthest_points > 0:
        start = int(np.argmax(scores[first]))
        pick = farthest_point_indices(np.asarray(contacts_m)[first], max_farthest_points, start=start)
        chosen = first[pick].tolist()
    taken = np.zeros(scores.shape[0], dtype=bool)
    taken[chosen] = True
    rest = np.flatnonzero(~taken & (scores >= second_threshold))
    rest = rest[np.argsort(-scores[rest], kind="stable")]
    fill = rest[: max(0, max_grasps - len(chosen))]
    return np.concatenate([np.asarray(chosen, dtype=np.int64), fill.astype(np.int64)])


def _major_axes(
    pts: NDArray[np.float64], labels: NDArray[np.int64], plane: SupportPlane
) -> NDArray[np.float64]:
    """(N, 3) unit horizontal major axis (in the support plane) of the cluster of each point (x if unlabelled)."""
    n = plane.normal
    u = np.cross(n, [1.0, 0.0, 0.0] if abs(n[0]) < 0.9 else [0.0, 1.0, 0.0])
    u /= np.linalg.norm(u)
    v = np.cross(n, u)
    out = np.tile(u, (pts.shape[0], 1))
    ok = labels >= 0
    if not ok.any():
        return out
    lab = labels[ok]
    q = np.stack([pts[ok] @ u, pts[ok] @ v], axis=1)
    k = int(lab.max()) + 1
    c = np.maximum(np.bincount(lab, minlength=k), 1)
    mu = np.stack([np.bincount(lab, weights=q[:, i], minlength=k) for i in range(2)], axis=1) / c[:, None]
    d = q - mu[lab]
    sxx = np.bincount(lab, weights=d[:, 0] ** 2, minlength=k)
    syy = np.bincount(lab, weights=d[:, 1] ** 2, minlength=k)
    sxy = np.bincount(lab, weights=d[:, 0] * d[:, 1], minlength=k)
    theta = 0.5 * np.arctan2(2 * sxy, sxx - syy)  # principal direction of the 2x2 covariance
    axis = np.cos(theta)[:, None] * u + np.sin(theta)[:, None] * v
    out[ok] = axis[lab]
    return out


def _unit(v: NDArray[np.float64]) -> NDArray[np.float64]:
    n = np.linalg.norm(v, axis=-1, keepdims=True)
    return v / np.maximum(n, 1e-12)


def _perp_basis(a: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Two unit vectors orthogonal to each (unit) row of ``a`` and to each other."""
    ref = np.where(np.abs(a[..., :1]) < 0.9, np.array([1.0, 0.0, 0.0]), np.array([0.0, 1.0, 0.0]))
    u = _unit(np.cross(a, ref))
    v = np.cross(a, u)
    return u, v


class AntipodalGraspGenerator:
    """Analytic single-view parallel-jaw grasp generator (see the module docstring).

    Example:
        >>> gen = AntipodalGraspGenerator(AntipodalConfig())
        >>> empty = PointCloud(points_cam_m=np.zeros((0, 3), np.float32))
        >>> len(gen.generate(empty, rng=np.random.default_rng(0)))
        0
    """

    def __init__(self, cfg: AntipodalConfig | None = None) -> None:
        self.cfg = cfg if cfg is not None else AntipodalConfig()
        g = self.cfg.gripper
        self.convention = GraspConvention(
            base_to_contact_m=g.base_to_contact_m,
            base_to_centre_m=g.finger_base_z_m,
            max_width_m=g.max_width_m,
        )
        warm_imports()

    # ------------------------------------------------------------------ public
    def generate(self, cloud: PointCloud, *, rng: np.random.Generator) -> GraspSet:
        """Grasp candidates on ``cloud``, in its camera frame.

        Args:
            cloud: points in the camera frame (the camera centre is the origin).
            rng: random generator (seeds, RANSAC, angle offsets).

        Returns:
            Up to ``max_grasps`` grasps, farthest-point picks first (an empty set when nothing
            graspable is found, e.g. for an empty or tiny cloud).
        """
        cfg = self.cfg
        pts = np.asarray(cloud.points_cam_m, dtype=np.float64)
        if pts.shape[0] < cfg.min_cloud_points:
            return self._empty()
        plane, is_obj, obstacle_mask = self._segment(pts, rng)
        obj_idx = np.flatnonzero(is_obj)
        obstacle = pts[obstacle_mask]
        completed = np.zeros(obstacle.shape[0], dtype=bool)  # obstacle points that complete hidden backs
        if obj_idx.shape[0] < cfg.min_cloud_points:
            return self._empty()
        tree = cKDTree(pts)
        depth_buffer = DepthBuffer(pts)
        rep_pos, rep_of = voxel_groups(pts[obj_idx], cfg.voxel_m)
        rep = obj_idx[rep_pos]
        sweep = pts[rep]
        normals, curvature = estimate_normals(
            pts, tree, k=cfg.normal_neighbors, query_idx=rep, workers=cfg.workers
        )
        labels, n_lab = connected_components(sweep, cfg.cluster_link_m)
        sizes = np.bincount(labels, minlength=n_lab)
        labels = np.where(sizes[labels] >= cfg.min_cluster_points, labels, -1)
        n_real = sweep.shape[0]
        if plane is not None and cfg.symmetric_completion:
            fov = field_of_view(pts)
            m_pts, m_nrm, m_src = symmetric_completion(
                sweep,
                normals,
                labels,
                plane,
                support_m=pts[obj_idx],
                support_labels=labels[rep_of],
                support_truncated=near_view_edge(pts[obj_idx], fov, cfg.view_edge_margin),
                depth_buffer=depth_buffer,
            )
            if m_pts.shape[0]:
                seen = depth_buffer.seen_through(m_pts, cfg.table_clearance_m)
                m_pts, m_nrm, m_src = m_pts[~seen], m_nrm[~seen], m_src[~seen]
                sweep = np.vstack([sweep, m_pts])
                normals = np.vstack([normals, m_nrm])
                curvature = np.concatenate([curvature, curvature[m_src]])
                labels = np.concatenate([labels, labels[m_src]])
                completed = np.concatenate(
                    [np.zeros(obstacle.shape[0], dtype=bool), np.ones(m_pts.shape[0], dtype=bool)]
                )
                obstacle = np.vstack([obstacle, m_pts])
        major = None if plane is None else _major_axes(sweep, labels, plane)
        cand = self._candidates(
            sweep, normals, plane, rng, labels=labels, n_real=n_real, major=major, curvature=curvature
        )
        if cand is None:
            return self._empty()
        contacts, approaches, baselines, widths, scores = cand
        g = cfg.gripper
        # 1) every candidate against a coarse subset of the obstacles (one point per voxel):
        #    any point inside the fingers or the palm is a real collision
        if obstacle.shape[0]:
            coarse = obstacle[voxel_representatives(obstacle, cfg.coarse_collision_voxel_m)]
            poses = _poses(contacts, approaches, baselines, widths, g.base_to_contact_m)
            keep = count_collisions(coarse, poses, widths, g) <= cfg.collision_tolerance_points
            contacts, approaches, baselines, widths, scores = (
                contacts[keep],
                approaches[keep],
                baselines[keep],
                widths[keep],
                scores[keep],
            )
        n_coarse = contacts.shape[0]
        # 2) the cheap tests on every survivor: the observed contact first, and the grasp must
        #    hold what the camera saw
        fov = field_of_view(pts)
        plausible = self._observed_first(contacts, baselines, widths, tree, depth_buffer, fov)
        contacts, approaches, baselines, widths, scores = (
            contacts[plausible],
            approaches[plausible],
            baselines[plausible],
            widths[plausible],
            scores[plausible],
        )
        n_plausible = contacts.shape[0]
        # 3) a spread-out pool of the best survivors against every obstacle point
        pool = select_grasps(
            contacts,
            scores,
            max_farthest_points=cfg.max_exact_checks // 2,
            max_grasps=cfg.max_exact_checks,
            first_threshold=cfg.first_score_threshold,
            second_threshold=cfg.second_score_threshold,
        )
        if pool.size == 0:
            return self._empty()
        contacts, approaches, baselines, widths, scores = (
            contacts[pool],
            approaches[pool],
            baselines[pool],
            widths[pool],
            scores[pool],
        )
        if obstacle.shape[0]:
            # one obstacle point per exact_collision_voxel_m voxel (a close-up cloud is far denser
            # than the gripper needs)
            keep, member = voxel_groups(obstacle, cfg.exact_collision_voxel_m)
            obstacle, completed = obstacle[keep], completed[keep]
            obstacle_weight = np.bincount(member, minlength=keep.size)  # points each one stands for
            obstacle_tree = cKDTree(obstacle)
            contacts, widths = _refine_jaws(
                obstacle, obstacle_tree, contacts, approaches, baselines, widths, cfg
            )
        poses = _poses(contacts, approaches, baselines, widths, g.base_to_contact_m)
        ok = np.ones(pool.size, dtype=bool)
        if obstacle.shape[0]:  # no vertex across a pad, judged on the dense cloud
            noise = plane.noise_m if plane is not None else 0.0
            tol = 1.5 * noise + cfg.exact_collision_voxel_m
            ok &= _jaw_vertices(
                obstacle, obstacle_tree, contacts, approaches, baselines, widths, cfg, tol
            ) <= (cfg.friction_half_angle_rad)
        n_contour = int(ok.sum())
        if plane is not None:
            ok &= _boxes_clear_of_plane(poses, widths, g, plane, cfg.table_inlier_m, cfg.hand_envelope_m)
        if obstacle.shape[0] and ok.any():
            hits = count_collisions(
                obstacle, poses[ok], widths[ok], g, tree=obstacle_tree, weights=obstacle_weight
            )
            ok[np.flatnonzero(ok)] = hits <= cfg.collision_tolerance_points
        idx = np.flatnonzero(ok)
        if idx.size == 0:
            return self._empty()
        # (the jaws moved a little: the observed contact first again)
        c_i, b_i = contacts[idx], baselines[idx]
        plausible = self._observed_first(c_i, b_i, widths[idx], tree, depth_buffer, fov)
        contacts[idx], baselines[idx] = c_i, b_i
        idx = idx[plausible]
        if idx.size == 0:
            return self._empty()
        sel = idx[
            select_grasps(
                contacts[idx],
                scores[idx],
                max_farthest_points=cfg.max_farthest_points,
                max_grasps=cfg.max_grasps,
                first_threshold=cfg.first_score_threshold,
                second_threshold=cfg.second_score_threshold,
            )
        ]
        log.debug(
            "antipodal: %d candidates, %d clear of the coarse obstacles, %d plausible, %d in the pool, "
            "%d pass the jaw silhouettes, %d collision-free and plausible, %d returned",
            len(cand[0]),
            n_coarse,
            n_plausible,
            pool.size,
            n_contour,
            idx.size,
            sel.size,
        )
        return GraspSet(
            contacts_m=contacts[sel].copy(),
            approaches=approaches[sel].copy(),
            baselines=baselines[sel].copy(),
            widths_m=widths[sel].copy(),
            scores=scores[sel].copy(),
            convention=self.convention,
        )

    # ------------------------------------------------------------------ steps
    def _observed_first(
        self,
        contacts: NDArray[np.float64],
        baselines: NDArray[np.float64],
        widths: NDArray[np.float64],
        tree: cKDTree,
        depth_buffer: DepthBuffer,
        fov: NDArray[np.float64],
    ) -> NDArray[np.bool_]:
        """Make the contact point the observed one; which grasps are plausible.

        Contact-GraspNet's contacts lie on the cloud: where the far jaw's contact is nearer to an
        observed point, the jaws are swapped (``contacts`` and ``baselines`` are modified in
        place; the pose is the same grasp turned half a turn about the approach). A grasp is
        plausible if one contact lies within ``max_observed_contact_m`` of an observed point
        (never a grasp on completed geometry only), both contacts are inside the field of view,
        and the middle of the closing region is not where the camera saw through.

        Returns:
            (N,) bool.
        """
        cfg = self.cfg
        far = contacts + widths[:, None] * baselines
        d_near, _ = tree.query(contacts, workers=cfg.workers)
        d_far, _ = tree.query(far, workers=cfg.workers)
        swap = d_far < d_near
        contacts[swap], far[swap] = far[swap], contacts[swap].copy()
        baselines[swap] = -baselines[swap]
        observed = np.minimum(d_near, d_far) <= cfg.max_observed_contact_m
        inside = ~near_view_edge(contacts, fov, 0.0) & ~near_view_edge(far, fov, 0.0)
        filled = ~depth_buffer.seen_through(
            contacts + 0.5 * widths[:, None] * baselines, cfg.table_clearance_m
        )
        return observed & inside & filled

    def _empty(self) -> GraspSet:
        z = np.zeros((0, 3))
        return GraspSet(
            contacts_m=z,
            approaches=z.copy(),
            baselines=z.copy(),
            widths_m=np.zeros(0),
            scores=np.zeros(0),
            convention=self.convention,
        )

    def _segment(
        self, pts: NDArray[np.float64], rng: np.random.Generator
    ) -> tuple[SupportPlane | None, NDArray[np.bool_], NDArray[np.bool_]]:
        """Support plane, object points and obstacle points of the cloud.

        Returns:
            ``(plane or None, is_object (N,), is_obstacle (N,))``: objects are the points above the
            support (by more than ``table_clearance_m``) over its footprint and off the other
            large planes; obstacles are all the points more than ``table_inlier_m`` above the
            support (everything without one).
        """
        cfg = self.cfg
        n = pts.shape[0]
        if cfg.table_ransac_iterations == 0:
            return None, np.ones(n, dtype=bool), np.ones(n, dtype=bool)
        sub = pts[voxel_representatives(pts, cfg.plane_voxel_m)]
        patches = find_planes(
            sub,
            rng=rng,
            inlier_m=cfg.table_inlier_m,
            iterations=cfg.table_ransac_iterations,
            max_planes=1 + cfg.max_environment_planes,
            min_inliers=max(3, cfg.min_cloud_points),
            hull_min_area_m2=cfg.table_min_area_m2,
        )
        # the support: a large patch that objects stand on
        support, best = None, -1.0
        for p in patches:
            if p.footprint_area_m2 < cfg.table_min_area_m2 or p.extent_m < cfg.table_min_extent_m:
                continue
            sd = p.plane.signed_distance(sub)
            band = (sd > cfg.table_clearance_m) & (sd < cfg.support_band_m)
            n_band = int(p.over_footprint(sub[band], cfg.footprint_margin_m).sum()) if band.any() else 0
            # (and, softly, a plane whose normal points up in the image: a table below a camera
            # held upright rather than an object's face or a wall seen from slightly above)
            score = p.footprint_area_m2 * (1.0 + n_band / 5.0) * (1.0 + max(0.0, -float(p.plane.normal[1])))
            if score > best:
                support, best = p, score
        if support is not None:
            sd = support.plane.signed_distance(pts)
            is_obj = (sd > cfg.table_clearance_m) & support.over_footprint(pts, cfg.footprint_margin_m)
            obstacle = sd > cfg.table_inlier_m
        else:
            is_obj = np.ones(n, dtype=bool)
            obstacle = np.ones(n, dtype=bool)
        for p in patches:  # walls, shelves: obstacles, never objects
            if (
                p is support
                or p.area_m2 < cfg.environment_min_area_m2
                or p.extent_m < cfg.environment_min_extent_m
            ):
                continue
            near = np.abs(p.plane.signed_distance(pts)) <= cfg.table_clearance_m
            near[near] = p.on_patch(pts[near])
            is_obj &= ~near
        plane = None if support is None else support.plane
        return plane, is_obj, obstacle

    def _seeds(
        self, pts: NDArray[np.float64], labels: NDArray[np.int64], rng: np.random.Generator
    ) -> NDArray[np.int64]:
        """Seed indices: farthest-point samples of each cluster, ~ sqrt(cluster size) of ``n_seeds`` each."""
        cfg = self.cfg
        ids = np.unique(labels[labels >= 0])
        if ids.size == 0:
            return np.zeros(0, dtype=np.int64)
        members = [np.flatnonzero(labels == i) for i in ids]
        w = np.sqrt([m.size for m in members])
        quota = np.maximum(np.round(cfg.n_seeds * w / w.sum()).astype(np.int64), cfg.min_seeds_per_object)
        out = []
        for m, k in zip(members, quota, strict=True):
            pick = farthest_point_indices(pts[m], int(k), start=int(rng.integers(m.size)))
            out.append(m[pick])
        return np.sort(np.concatenate(out))

    def _frames(
        self,
        sp: NDArray[np.float64],
        ns: NDArray[np.float64],
        plane: SupportPlane | None,
        rng: np.random.Generator,
        major: NDArray[np.float64] | None = None,
    ) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64], NDArray[np.bool_]] | None:
        """Orientations per seed: ``(A, B, Y, ok)``, (S, O, 3) x3 and (S, O), ``Y = A x B`` (None: no approach).

        ``major``: (S, 3) horizontal major axis of each seed's object (the ``"side"`` approaches).
        """
        cfg = self.cfg
        n_seeds = sp.shape[0]
        ray = _unit(sp)
        cos_max = math.cos(cfg.max_approach_angle_rad)
        top = None if plane is None else np.broadcast_to(-plane.normal, sp.shape)
        nb = cfg.n_baseline_angles
        appr, fan = [], []  # approaches; whether their baselines fan out around the minor axis
        for kind in cfg.approaches:
            if kind == "ray":
                appr.append(ray)
            elif kind == "normal":
                appr.append(-ns)
            elif kind == "top" and top is not None:
                appr.append(top)
            elif kind == "between":
                appr.append(_unit(ray + top) if top is not None else _unit(ray - ns))
            elif kind in ("side", "side_tilted") and top is not None and major is not None:
                e1 = major * np.where(np.einsum("si,si->s", major, ray) < 0, -1.0, 1.0)[:, None]
                t = 0.0 if kind == "side" else cfg.side_tilt_rad
                appr.append(_unit(math.cos(t) * e1 + math.sin(t) * top))
                fan.append(len(appr) - 1)
                continue
            else:
                continue
        if not appr:  # e.g. only "top" requested and no support plane
            return None
        A = np.stack(appr, axis=1)  # (S, nA, 3)
        a_ok = np.einsum("sai,si->sa", A, ray) >= cos_max
        n_a = A.shape[1]
        u, v = _perp_basis(A)
        phase = rng.uniform(0.0, math.pi / nb, size=(n_seeds, 1, 1))
        ang = np.broadcast_to(
            phase + np.arange(nb)[None, None, :] * (math.pi / nb), (n_seeds, n_a, nb)
        ).copy()
        if fan:
            # "side" approaches: baselines around the object's minor axis (the one closed across),
            # at 0, +-s, +-2s, ... with s = side_fan_step_rad; u = the minor axis itself
            e2 = _unit(np.cross(A[:, fan, :], top[:, None, :] if top is not None else A[:, fan, :]))
            u[:, fan, :] = e2
            v[:, fan, :] = np.cross(A[:, fan, :], e2)
            k = np.arange(nb)
            steps = np.where(k % 2 == 1, (k + 1) // 2, -(k // 2)) * cfg.side_fan_step_rad
            ang[:, fan, :] = steps[None, None, :]
        B = (
            np.cos(ang)[..., None] * u[:, :, None, :] + np.sin(ang)[..., None] * v[:, :, None, :]
        )  # (S, nA, nb, 3)
        bn = (
            ns[:, None, :] - np.einsum("si,sai->sa", ns, A)[..., None] * A
        )  # normal projected orthogonal to a
        bn_norm = np.linalg.norm(bn, axis=-1)
        B = np.concatenate([B, _unit(bn)[:, :, None, :]], axis=2)  # (S, nA, nb + 1, 3)
        b_ok = np.concatenate([np.ones((n_seeds, n_a, nb), bool), (bn_norm > 0.3)[:, :, None]], axis=2)
        A_full = np.broadcast_to(A[:, :, None, :], B.shape)
        Y = np.cross(A_full, B)
        n_o = n_a * (nb + 1)
        ok = (a_ok[:, :, None] & b_ok).reshape(n_seeds, n_o)
        return (
            np.ascontiguousarray(A_full.reshape(n_seeds, n_o, 3)),
            B.reshape(n_seeds, n_o, 3),
            Y.reshape(n_seeds, n_o, 3),
            ok,
        )

    def _candidates(
        self,
        sweep: NDArray[np.float64],
        normals: NDArray[np.float64],
        plane: SupportPlane | None,
        rng: np.random.Generator,
        *,
        labels: NDArray[np.int64],
        n_real: int,
        major: NDArray[np.float64] | None = None,
        curvature: NDArray[np.float64] | None = None,
    ) -> tuple[NDArray[np.float64], ...] | None:
        """Jaw sweep: one candidate per (seed, orientation) at its most promising depth.

        Seeds lie on the first ``n_real`` (observed) points, spread over each object (cluster
        ``labels``; -1: too small to be grasped) in proportion to the square root of its size,
        at least ``min_seeds_per_object`` each; the points after them complete hidden surfaces.

        Returns:
            ``(contacts (K, 3), approaches (K, 3), baselines (K, 3), widths (K,), scores (K,))`` of
            the valid frames, or None.
        """
        cfg, g = self.cfg, self.cfg.gripper
        n_sweep = sweep.shape[0]
        if curvature is None:
            curvature = np.zeros(n_sweep)
        if n_sweep < 3:
            return None
        geo = _SweepGeometry.build(cfg)
        deltas = np.asarray(cfg.depth_steps_m)

        # ---- seeds and their frames
        seeds = self._seeds(sweep[:n_real], labels[:n_real], rng)
        if seeds.size == 0:
            return None
        n_seeds = seeds.size
        sp, ns = sweep[seeds], normals[seeds]
        frames = self._frames(sp, ns, plane, rng, None if major is None else major[seeds])
        if frames is None:
            return None
        A_o, B_o, Y_o, o_ok = frames
        n_o = A_o.shape[1]
        n_so = n_seeds * n_o

        # ---- slab entries of every (seed, orientation) (points with |y| <= finger width / 2),
        #      on a coarser subsample (and the seeds) for the coarse pass
        nbl = cfg.n_baseline_angles + 1
        coarse = np.union1d(voxel_representatives(sweep, cfg.coarse_sweep_voxel_m), seeds)
        so, _, ex, _, ez = _slab_entries(
            sweep[coarse],
            sp,
            A_o,
            B_o,
            Y_o,
            o_ok,
            geo,
            n_baselines=nbl,
            labels=labels[coarse],
            seed_labels=labels[seeds],
        )

        # ---- coarse pass (bins only): the most promising depth of each (seed, orientation)
        # per (seed, orientation): seed height above the table, axis components along its normal
        table = None
        if plane is not None:
            nrm = plane.normal
            table = (
                plane.signed_distance(sp).repeat(n_o),
                (A_o @ nrm).reshape(-1),
                np.abs(B_o @ nrm).reshape(-1),
                np.abs(Y_o @ nrm).reshape(-1),
            )
        best_j = _coarse_best_depth(so, ex, ez, n_so, deltas, geo, cfg, table)  # (n_so,), -1 = none
        so_f = np.flatnonzero(best_j >= 0)
        if so_f.size == 0:
            return None
        j_f = best_j[so_f]
        n_f = so_f.size

        # ---- exact pass on the surviving frames, at their depth, on every sweep point
        sf, of = so_f // n_o, so_f % n_o
        fr, pt_f, ex_f, ey_f, zz = _frame_entries(
            sweep,
            sp,
            sf,
            A_o[sf, of],
            B_o[sf, of],
            Y_o[sf, of],
            deltas[j_f],
            geo,
            labels=labels,
            seed_labels=labels[seeds],
        )
        counts = np.bincount(fr, minlength=n_f)
        if not counts.all():  # (a frame always holds the seed; be safe anyway)
            kept = counts > 0
            fr = (np.cumsum(kept) - 1)[fr]
            so_f, j_f = so_f[kept], j_f[kept]
            n_f = so_f.size
            if n_f == 0:
                return None
        starts = np.searchsorted(fr, np.arange(n_f))

        in_fing = (zz >= -geo.flen) & (zz <= geo.tip)
        xb = np.clip(np.floor((ex_f - geo.x_lo) / geo.bw).astype(np.int64), 0, geo.n_bins - 1)
        occ = np.zeros(n_f * geo.n_bins, dtype=bool)
        occ[fr[in_fing] * geo.n_bins + xb[in_fing]] = True
        l_end, r_end, run_ok = _find_runs(occ.reshape(n_f, geo.n_bins), geo.b0, geo.gap_bins)

        in_run = in_fing & (xb >= l_end[fr]) & (xb <= r_end[fr])
        xmin = np.minimum.reduceat(np.where(in_run, ex_f, np.inf), starts)
        xmax = np.maximum.reduceat(np.where(in_run, ex_f, -np.inf), starts)
        zmin = np.minimum.reduceat(np.where(in_run, zz, np.inf), starts)
        n_run = np.bincount(fr[in_run], minlength=n_f)
        span = xmax - xmin
        width = np.minimum(span + cfg.extra_opening_m, g.max_width_m)
        valid = (
            run_ok
            & (span <= g.max_width_m - 2 * cfg.min_clearance_m)
            & (n_run >= max(1, cfg.min_points_between_jaws))
        )
        xc = 0.5 * (xmin + xmax)

        # fingers (extended past the tips) and the front of the palm must not hold object points
        dx = np.abs(ex_f - xc[fr])
        hw = 0.5 * width[fr]
        hit = (dx >= hw) & (dx <= hw + g.finger_thickness_m) & (zz >= -geo.flen)
        hit |= (zz < -geo.flen) & (dx <= g.palm_width_m / 2)
        valid &= np.bincount(fr[hit], minlength=n_f) <= cfg.collision_tolerance_points

        # bins across the pad (the jaws' silhouettes)
        nyb = cfg.contour_bins
        yb = np.clip(np.floor((ey_f + geo.half_f) / (2 * geo.half_f / nyb)).astype(np.int64), 0, nyb - 1)
        noise = plane.noise_m if plane is not None else 0.0

        seed_f = so_f // n_o
        o_f = so_f % n_o
        b_f = B_o[seed_f, o_f]
        a_f = A_o[seed_f, o_f]
        near_hi = in_run & (ex_f >= xmax[fr] - cfg.near_contact_m)
        near_lo = in_run & (ex_f <= xmin[fr] + cfg.near_contact_m)

        wide_hi = in_run & (ex_f >= xmax[fr] - cfg.contact_band_width_m)
        wide_lo = in_run & (ex_f <= xmin[fr] + cfg.contact_band_width_m)
        ray_f = _unit(sp[seed_f])
        cos_hi, face_hi, view_hi, reach_hi, top_hi = _contact_stats(
            normals, b_f, a_f, ray_f, pt_f, fr, zz, near_hi, n_f
        )
        cos_lo, face_lo, view_lo, reach_lo, top_lo = _contact_stats(
            normals, b_f, a_f, ray_f, pt_f, fr, zz, near_lo, n_f
        )

        origin = sp[seed_f] + deltas[j_f][:, None] * a_f  # contact line through the seed, at depth delta
        contact = origin + (xc - 0.5 * width)[:, None] * b_f
        centre = origin + xc[:, None] * b_f - (g.base_to_contact_m - g.finger_base_z_m) * a_f
        q_view = np.einsum("fi,fi->f", a_f, _unit(centre))  # cos(approach, viewing ray to the grasp centre)
        valid &= q_view >= math.cos(cfg.max_approach_angle_rad)
        if plane is not None:
            poses = _poses(contact, a_f, b_f, width, g.base_to_contact_m)
            valid &= _boxes_clear_of_plane(poses, width, g, plane, cfg.table_inlier_m, cfg.hand_envelope_m)

        # classify each contact
        alpha = cfg.friction_half_angle_rad
        cos_face = math.cos(cfg.inferred_face_max_angle_rad)
        cos_view = math.cos(cfg.inferred_view_max_angle_rad)
        # a band: the points within contact_band_width_m of the extreme run along a for a while,
        # the surface is tangent to the approach there (a smooth silhouette, a side face seen
        # nearly edge-on). Depth noise spreads points along the rays, so the band must be longer
        # than the noise.
        band_min = max(cfg.contact_band_min_depth_m, cfg.contact_band_noise_factor * noise)
        band_hi = _depth_extent(zz, wide_hi, starts) >= band_min
        band_lo = _depth_extent(zz, wide_lo, starts) >= band_min
        # a contact is verified (1) by its normals: the mean outward normal of its points
        #     (observed or completed; less its component along a at a band, as PCA normals are
        #     biased toward the camera at silhouettes) in the friction cone of the jaw (+b at the
        #     far jaw, -b at the first one), unless its points' curvature says they lie on an
        #     edge, whose mean normal is the bisector of its faces (the very baseline that
        #     squeezes it); or (2) as a band whose plane is not tilted across the pad at a fixed
        #     depth (the partial slope of b on the pad coordinate: a can closed by a baseline
        #     tilted off its section also runs along a)
        ang_hi = _cone_angle(normals, pt_f, fr, near_hi, n_f, b_f, a_f, band_hi)
        ang_lo = _cone_angle(normals, pt_f, fr, near_lo, n_f, -b_f, a_f, band_lo)
        ang_hi[_mean_of(curvature, pt_f, fr, near_hi, n_f) > cfg.max_contact_curvature] = np.inf
        ang_lo[_mean_of(curvature, pt_f, fr, near_lo, n_f) > cfg.max_contact_curvature] = np.inf
        tilt_hi = np.where(band_hi, _partial_tilt(ex_f, ey_f, zz, fr, wide_hi, n_f), np.inf)
        tilt_lo = np.where(band_lo, _partial_tilt(ex_f, ey_f, zz, fr, wide_lo, n_f), np.inf)
        ang_hi, ang_lo = np.minimum(ang_hi, tilt_hi), np.minimum(ang_lo, tilt_lo)
        ver_hi, ver_lo = ang_hi <= alpha, ang_lo <= alpha
        # the silhouette of each jaw across the pad (the extreme along b in each of contour_bins
        # bins) must lie in the friction cone: no tilt (least-squares slope), no vertex (a box
        # squeezed along its diagonal), beyond what the sampling and the noise explain
        key = fr[in_run] * nyb + yb[in_run]
        cmax = np.full(n_f * nyb, -np.inf)
        cmin = np.full(n_f * nyb, np.inf)
        np.maximum.at(cmax, key, ex_f[in_run])
        np.minimum.at(cmin, key, ex_f[in_run])
        yc = (np.arange(nyb) + 0.5) * (2 * geo.half_f / nyb) - geo.half_f
        peak_tol = 0.5 * cfg.voxel_m + 1.5 * noise  # sparse bins and noise lower a bin's extreme
        th_hi, cov_hi = _silhouette_angle(cmax.reshape(n_f, nyb), yc, peak_tol)
        th_lo, cov_lo = _silhouette_angle(-cmin.reshape(n_f, nyb), yc, peak_tol)
        valid &= (th_hi <= alpha) & (th_lo <= alpha)
        ang_hi, ang_lo = np.maximum(ang_hi, th_hi), np.maximum(ang_lo, th_lo)
        # (3) inferred: the edge of a face the gripper approaches head-on and the camera sees
        #     well, a crease whose hidden side face continues along a (a box seen from one side),
        #     not the grazing visibility boundary of a rounded object. The face must be flat up to
        #     the edge: its normals at the edge and 1-2 cm inside agree (a sphere's cap does not).
        cos_flat = math.cos(cfg.inferred_flatness_max_angle_rad)
        inner_hi = in_run & (ex_f <= xmax[fr] - 0.01) & (ex_f >= xmax[fr] - 0.02)
        inner_lo = in_run & (ex_f >= xmin[fr] + 0.01) & (ex_f <= xmin[fr] + 0.02)
        flat_hi = _normal_agreement(normals, pt_f, fr, near_hi, inner_hi, n_f) >= cos_flat
        flat_lo = _normal_agreement(normals, pt_f, fr, near_lo, inner_lo, n_f) >= cos_flat
        inf_hi = ~ver_hi & (face_hi >= cos_face) & (view_hi >= cos_view) & flat_hi
        inf_lo = ~ver_lo & (face_lo >= cos_face) & (view_lo >= cos_view) & flat_lo
        valid &= (ver_hi | inf_hi) & (ver_lo | inf_lo)
        # the hidden face of an inferred contact reaches the contact line; the object must be
        # seen to extend that far along a at the verified contact
        tol = cfg.near_contact_m + cfg.max_contact_offset_m / 2
        valid &= ~inf_lo | (-reach_lo <= np.where(ver_hi, reach_hi - top_hi, -np.inf) + tol)
        valid &= ~inf_hi | (-reach_hi <= np.where(ver_lo, reach_lo - top_lo, -np.inf) + tol)
        if cfg.require_verified_contact:
            valid &= ver_hi | ver_lo
        if cfg.inferred_contact_weight <= 0:
            valid &= ver_hi & ver_lo
        # a verified contact must be where the fingers are: near the contact line
        valid &= ~ver_hi | (reach_hi >= -cfg.max_contact_offset_m)
        valid &= ~ver_lo | (reach_lo >= -cfg.max_contact_offset_m)

        def side_quality(ang: NDArray, ver: NDArray, reach: NDArray) -> NDArray:
            off = 1.0 - 0.5 * np.clip(-reach / cfg.max_contact_offset_m, 0.0, 1.0)
            q_ver = np.clip(1.0 - 0.5 * ang / alpha, 0.0, 1.0) * off
            return np.where(ver, q_ver, cfg.inferred_contact_weight)

        q_anti = np.sqrt(side_quality(ang_hi, ver_hi, reach_hi) * side_quality(ang_lo, ver_lo, reach_lo))
        q_depth = np.clip(-zmin / cfg.depth_reference_m, 0.0, 1.0)
        q_cover = 0.5 * (cov_hi + cov_lo)
        q_count = np.clip(n_run / cfg.count_reference, 0.0, 1.0)
        score = (
            q_anti
            * (0.4 + 0.6 * (0.5 * q_depth + 0.25 * q_cover + 0.25 * q_count))
            * (0.8 + 0.2 * np.clip(q_view, 0, 1))
        )
        score = np.where(valid & np.isfinite(score), np.clip(score, 0.0, 1.0), -1.0)

        fi = np.flatnonzero(score >= 0)  # one frame per (seed, orientation)
        if fi.size == 0:
            return None
        return contact[fi], a_f[fi].copy(), b_f[fi].copy(), width[fi], score[fi]


@dataclass(frozen=True, slots=True)
class _SweepGeometry:
    """Derived sizes of the jaw sweep (metres; bins along the baseline of size ``bw``)."""

    half_f: float  # half finger width (slab half-thickness along a x b)
    flen: float  # finger length behind the contact line
    tip: float  # finger tip beyond the contact line
    z_ext: float  # end of the virtual finger extension beyond the contact line
    bw: float  # bin size along b
    gap_bins: int  # empty bins needed beside the run for a finger
    finger_bins: int  # bins spanned by the extra opening / 2 + finger thickness
    x_win: float  # half window along b
    n_bins: int
    b0: int  # bin holding x = 0 (the seed)
    x_lo: float  # left edge of bin 0
    palm_front: float  # depth behind the contact line to which the palm is checked in the sweep
    z_rel_lo: float  # z range (relative to the seed) of the entries
    z_rel_hi: float
    radius: float  # neighbourhood radius around a seed

    @staticmethod
    def build(cfg: AntipodalConfig) -> _SweepGeometry:
        g = cfg.gripper
        half_f = g.finger_width_m / 2
        flen = g.base_to_contact_m - g.finger_base_z_m
        tip = g.finger_tip_z_m - g.base_to_contact_m
        z_ext = tip + cfg.finger_extension_m
        bw = cfg.bin_m
        finger_bins = int(math.ceil((cfg.extra_opening_m / 2 + g.finger_thickness_m) / bw))
        gap_bins = finger_bins + 1
        x_win = g.max_width_m + gap_bins * bw
        n_bins = 2 * int(math.ceil(x_win / bw)) + 1
        b0 = n_bins // 2
        deltas = cfg.depth_steps_m
        palm_front = min(flen + cfg.palm_sweep_depth_m, g.base_to_contact_m - g.palm_base_z_m)
        z_rel_lo = -palm_front + deltas[0]
        z_rel_hi = z_ext + deltas[-1]
        radius = math.sqrt(x_win**2 + half_f**2 + max(abs(z_rel_lo), z_rel_hi) ** 2)
        return _SweepGeometry(
            half_f=half_f,
            flen=flen,
            tip=tip,
            z_ext=z_ext,
            bw=bw,
            gap_bins=gap_bins,
            finger_bins=finger_bins,
            x_win=x_win,
            n_bins=n_bins,
            b0=b0,
            x_lo=-(b0 + 0.5) * bw,
            palm_front=palm_front,
            z_rel_lo=z_rel_lo,
            z_rel_hi=z_rel_hi,
            radius=radius,
        )


def _slab_entries(
    sweep: NDArray[np.float64],
    sp: NDArray[np.float64],
    A_o: NDArray[np.float64],
    B_o: NDArray[np.float64],
    Y_o: NDArray[np.float64],
    o_ok: NDArray[np.bool_],
    geo: _SweepGeometry,
    chunk: int = 16,
    *,
    n_baselines: int,
    labels: NDArray[np.int64] | None = None,
    seed_labels: NDArray[np.int64] | None = None,
    frame_depth: NDArray[np.float64] | None = None,
) -> tuple[NDArray, ...]:
    """Points of each (seed, orientation) finger slab, in the frame ``[b, a x b, a]`` at the seed.

    With ``frame_depth`` ((S, O) contact-line depth per frame, NaN: skip the frame) only the
    given frames are swept, and only their points in the depth range of the gripper at that depth
    (``[depth - palm_front, depth + z_ext]``); each point is tested against those frames only.

    Orientations come in blocks of ``n_baselines`` sharing one approach. Per seed and approach
    the neighbours are first cut to the cylinder the slabs of all its baselines lie in (the depth
    range along ``a``, the half window across it), then tested against each slab. Seeds are
    processed in chunks, their neighbourhoods padded with a far-away point. With ``labels``, a
    seed sees only the points of its own object (the others are obstacles, checked afterwards).

    Returns:
        ``(so, point, x, y, z)`` flat arrays sorted by ``so = seed * O + orientation``.
    """
    n_seeds, n_o = o_ok.shape
    nbl = n_baselines
    n_a = n_o // nbl
    A = A_o[:, ::nbl, :]  # (S, nA, 3)
    Bm = B_o.reshape(n_seeds, n_a, nbl, 3)
    Ym = Y_o.reshape(n_seeds, n_a, nbl, 3)
    u, v = _perp_basis(A)  # per-approach basis across a
    # each baseline b = cos(phi) u + sin(phi) v and a x b = -sin(phi) u + cos(phi) v
    cphi = np.einsum("sanj,saj->san", Bm, u).astype(np.float32)
    sphi = np.einsum("sanj,saj->san", Bm, v).astype(np.float32)
    ysgn = np.sign(np.einsum("sanj,saj->san", Ym, v)).astype(np.float32)  # a x b = ysgn (-sin u + cos v)
    MT = np.concatenate([u, v, A], axis=1).astype(np.float32)  # (S, 3 nA, 3): rows u..., v..., a...
    n_rows = n_seeds * n_a
    # per row (seed, approach), per baseline: x = qu c + qv s, y = qv cy - qu sy, and the frame's
    # depth (NaN: not swept) in one table, gathered once per point
    tab = np.empty((n_rows, 5, nbl), dtype=np.float32)
    tab[:, 0] = cphi.reshape(n_rows, nbl)
    tab[:, 1] = sphi.reshape(n_rows, nbl)
    tab[:, 2] = (cphi * ysgn).reshape(n_rows, nbl)
    tab[:, 3] = (sphi * ysgn).reshape(n_rows, nbl)
    ok_tab = o_ok.reshape(n_rows, nbl)
    row_lo = np.full(n_rows, geo.z_rel_lo, dtype=np.float32)
    row_hi = np.full(n_rows, geo.z_rel_hi, dtype=np.float32)
    seeds_todo = np.arange(n_seeds)
    if frame_depth is not None:  # the fine stage: the listed frames of each row only
        dep = frame_depth.reshape(n_rows, nbl)
        surv = np.isfinite(dep) & ok_tab
        ok_tab = surv
        tab[:, 4] = np.where(surv, dep, 0.0)
        row_lo = (np.where(surv, dep, np.inf).min(axis=1) - geo.palm_front).astype(np.float32)
        row_hi = (np.where(surv, dep, -np.inf).max(axis=1) + geo.z_ext).astype(np.float32)
        seeds_todo = np.flatnonzero(surv.reshape(n_seeds, -1).any(axis=1))
    pairs = cKDTree(sp).sparse_distance_matrix(cKDTree(sweep), geo.radius, output_type="ndarray")
    if labels is not None and seed_labels is not None:
        pairs = pairs[labels[pairs["j"]] == seed_labels[pairs["i"]]]
    order = group_order(pairs["i"], n_seeds)
    point = pairs["j"][order]
    lens = np.bincount(pairs["i"], minlength=n_seeds)
    first = np.concatenate([[0], np.cumsum(lens)[:-1]])
    pts32 = np.vstack([sweep, np.full((1, 3), 1e6)]).astype(np.float32)
    sp32 = sp.astype(np.float32)
    far = sweep.shape[0]
    half_f, x_win = np.float32(geo.half_f), np.float32(geo.x_win)
    palm_front, z_ext = np.float32(geo.palm_front), np.float32(geo.z_ext)
    by_size = seeds_todo[np.argsort(lens[seeds_todo], kind="stable")]  # chunks of similar sizes pad little
    out_so, out_p, out_x, out_y, out_z = [], [], [], [], []
    for c0 in range(0, by_size.size, chunk):
        ids = by_size[c0 : c0 + chunk]
        m = int(lens[ids].max())
        if m == 0:
            continue
        col = np.arange(m)[None, :]
        idx = np.where(
            col < lens[ids][:, None],
            point[np.minimum(first[ids][:, None] + col, max(point.size - 1, 0))],
            far,
        )
        rel = (pts32[idx] - sp32[ids][:, None, :]).transpose(0, 2, 1)  # (k, 3, m)
        uvz = np.matmul(MT[ids], rel)  # (k, 3 nA, m): u..., v..., z... of every point per approach
        qu = uvz[:, :n_a, :, None]  # (k, nA, m, 1)
        qv = uvz[:, n_a : 2 * n_a, :, None]
        z = uvz[:, 2 * n_a :, :, None]
        rows = ids[:, None] * n_a + np.arange(n_a)[None, :]  # (k, nA)
        t = tab[rows][:, :, None]  # (k, nA, 1, 5, nbl)
        x = qu * t[..., 0, :] + qv * t[..., 1, :]  # (k, nA, m, nbl)
        y = qv * t[..., 2, :] - qu * t[..., 3, :]
        keep = (np.abs(y) <= half_f) & (np.abs(x) <= x_win) & ok_tab[rows][:, :, None, :]
        keep &= (z >= row_lo[rows][..., None, None]) & (z <= row_hi[rows][..., None, None])
        if frame_depth is not None:
            zr = z - t[..., 4, :]
            keep &= (zr >= -palm_front) & (zr <= z_ext)
        fk = np.flatnonzero(keep)  # (c, a, p, j) order
        j = fk % nbl
        fp = fk // nbl  # (c, a, p)
        pp = fp % m
        ca = fp // m  # (c, a)
        out_so.append(ids[ca // n_a] * n_o + (ca % n_a) * nbl + j)
        out_p.append(idx.reshape(-1)[(ca // n_a) * m + pp])
        out_x.append(x.reshape(-1)[fk])
        out_y.append(y.reshape(-1)[fk])
        out_z.append(uvz[:, 2 * n_a :].reshape(-1)[fp])
    if not out_so:
        z0 = np.zeros(0, dtype=np.float32)
        return np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64), z0, z0.copy(), z0.copy()
    so = np.concatenate(out_so)
    srt = group_order(so, n_seeds * n_o)
    return (
        so[srt],
        np.concatenate(out_p)[srt],
        np.concatenate(out_x)[srt],
        np.concatenate(out_y)[srt],
        np.concatenate(out_z)[srt],
    )


def _frame_entries(
    sweep: NDArray[np.float64],
    sp: NDArray[np.float64],
    seed_f: NDArray[np.int64],
    A_f: NDArray[np.float64],
    B_f: NDArray[np.float64],
    Y_f: NDArray[np.float64],
    depth_f: NDArray[np.float64],
    geo: _SweepGeometry,
    *,
    labels: NDArray[np.int64] | None = None,
    seed_labels: NDArray[np.int64] | None = None,
    chunk: int = 48,
) -> tuple[NDArray, ...]:
    """Points of the finger slab of each frame within the gripper's depth range at the frame's depth.

    Args:
        sweep: (P, 3) points.
        sp: (S, 3) seeds.
        seed_f: (F,) seed of each frame.
        A_f, B_f, Y_f: (F, 3) approach, baseline and ``a x b`` of each frame.
        depth_f: (F,) contact-line depth beyond the seed along ``a``.
        geo: sweep geometry.
        labels, seed_labels: with them, a frame sees only the points of its seed's object.
        chunk: frames processed together.

    Returns:
        ``(frame, point, x, y, z)`` flat arrays sorted by frame; ``z`` relative to the contact
        line, in ``[-palm_front, z_ext]``.
    """
    n_seeds = sp.shape[0]
    pairs = cKDTree(sp).sparse_distance_matrix(cKDTree(sweep), geo.radius, output_type="ndarray")
    if labels is not None and seed_labels is not None:
        pairs = pairs[labels[pairs["j"]] == seed_labels[pairs["i"]]]
    order = group_order(pairs["i"], n_seeds)
    point = pairs["j"][order]
    lens = np.bincount(pairs["i"], minlength=n_seeds)
    first = np.concatenate([[0], np.cumsum(lens)[:-1]])
    pts32 = np.vstack([sweep, np.full((1, 3), 1e6)]).astype(np.float32)
    far = sweep.shape[0]
    # rows b, a x b, a; origin at the contact line through the seed
    R = np.stack([B_f, Y_f, A_f], axis=1).astype(np.float32)  # (F, 3, 3)
    org = (sp[seed_f] + depth_f[:, None] * A_f).astype(np.float32)
    half_f, x_win = np.float32(geo.half_f), np.float32(geo.x_win)
    z_lo, z_hi = np.float32(-geo.palm_front), np.float32(geo.z_ext)
    by_size = np.argsort(lens[seed_f], kind="stable")
    out = [[], [], [], [], []]
    for c0 in range(0, by_size.size, chunk):
        fi = by_size[c0 : c0 + chunk]
        sd = seed_f[fi]
        m = int(lens[sd].max())
        if m == 0:
            continue
        col = np.arange(m)[None, :]
        idx = np.where(
            col < lens[sd][:, None], point[np.minimum(first[sd][:, None] + col, max(point.size - 1, 0))], far
        )
        loc = np.matmul(R[fi], (pts32[idx] - org[fi][:, None, :]).transpose(0, 2, 1))  # (F, 3, m)
        x, y, z = loc[:, 0], loc[:, 1], loc[:, 2]
        keep = (np.abs(y) <= half_f) & (np.abs(x) <= x_win) & (z >= z_lo) & (z <= z_hi)
        c, q = np.nonzero(keep)
        out[0].append(fi[c])
        out[1].append(idx[c, q])
        out[2].append(x[c, q])
        out[3].append(y[c, q])
        out[4].append(z[c, q])
    if not out[0]:
        z0 = np.zeros(0)
        return np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64), z0, z0.copy(), z0.copy()
    fr = np.concatenate(out[0])
    srt = group_order(fr, int(seed_f.size))
    return (
        fr[srt],
        np.concatenate(out[1])[srt],
        np.concatenate(out[2])[srt].astype(np.float64),
        np.concatenate(out[3])[srt].astype(np.float64),
        np.concatenate(out[4])[srt].astype(np.float64),
    )


def _window_any(occ: NDArray[np.bool_], k: int) -> NDArray[np.bool_]:
    """Sliding any: ``out[:, j] = occ[:, j : j + k].any(axis=1)``, shape (F, n - k + 1)."""
    n = occ.shape[1]
    out = occ[:, : n - k + 1].copy()
    for i in range(1, k):
        out |= occ[:, i : n - k + 1 + i]
    return out


def _find_runs(occ: NDArray[np.bool_], b0: int, gap_bins: int) -> tuple[NDArray, NDArray, NDArray]:
    """Run of bins around ``b0`` bounded on each side by ``gap_bins`` empty bins.

    Args:
        occ: (F, n_bins) occupancy.
        b0: anchor bin.
        gap_bins: empty bins that end the run.

    Returns:
        ``(first_bin (F,), last_bin (F,), bounded (F,))``; bins are meaningful where ``bounded``.
    """
    gap = ~_window_any(occ, gap_bins)  # gap[:, j]: bins j .. j + k - 1 empty
    right = gap[:, b0 + 1 :]
    left = gap[:, : b0 - gap_bins + 1]
    r_end = b0 + np.argmax(right, axis=1)  # last run bin = first gap start - 1
    l_end = (left.shape[1] - 1 - np.argmax(left[:, ::-1], axis=1)) + gap_bins
    return l_end, r_end, right.any(axis=1) & left.any(axis=1)


def _coarse_best_depth(
    so: NDArray[np.int64],
    ex: NDArray[np.float64],
    ez: NDArray[np.float64],
    n_so: int,
    deltas: NDArray[np.float64],
    geo: _SweepGeometry,
    cfg: AntipodalConfig,
    table: tuple[NDArray[np.float64], ...] | None = None,
) -> NDArray[np.int64]:
    """Per (seed, orientation), the depth index worth an exact evaluation (-1: none).

    On an occupancy grid only (bins of ``bin_m`` along ``b``, 5 mm along ``a``): the run must hold
    the seed, be bounded, not wider than the gripper and free of object points where the
    extended fingers go or in front of the palm, and the gripper boxes must keep ``table_inlier_m`` off the support plane
    (``table``: seed heights above it and ``a . n``, ``|b . n|``, ``|(a x b) . n|`` per (seed,
    orientation)). Among such depths, prefer one where the points at the run's ends reach the
    contact line (the fingers touch the object rather than the air past it); ties go to the
    deeper one.
    """
    g = cfg.gripper
    dz = 0.005
    nb = geo.n_bins
    kd = np.round(deltas / dz).astype(np.int64)  # contact line of each depth, in cells
    nf = int(round(geo.flen / dz))
    ne = max(1, int(round((geo.z_ext - geo.tip) / dz)))
    npf = int(round((geo.palm_front - geo.flen) / dz))  # front of the palm, in cells
    c_lo = int(kd.min()) - nf - npf
    nz = int(kd.max()) + ne - c_lo
    zc = np.floor((ez - geo.tip) / dz).astype(np.int64) - c_lo  # cell c: z in tip + (c + c_lo + [0, 1)) dz
    inside = (zc >= 0) & (zc < nz)
    xb = np.clip(np.floor((ex - geo.x_lo) / geo.bw).astype(np.int64), 0, nb - 1)
    # occupancy as one bit per depth cell (bit 31 - c for cell c) of a uint32 per (frame, bin)
    if nz > 32:  # pragma: no cover - the gripper and depth steps keep nz well below 32
        raise ValueError(f"coarse pass: {nz} depth cells do not fit 32 bits")
    bits = np.zeros(n_so * nb * 32, dtype=bool)
    bits[((so * nb + xb) * 32 + zc)[inside]] = True
    M = np.packbits(bits.reshape(-1, 32), axis=1).view(">u4").reshape(n_so, nb).astype(np.uint32)

    def cells(lo: int, hi: int) -> np.uint32:  # mask of cells lo .. hi - 1
        return np.uint32(sum(1 << (31 - c) for c in range(max(lo, 0), min(hi, nz))))

    rows = np.arange(n_so)
    k = geo.finger_bins
    pad = np.zeros((n_so, k + 2), dtype=bool)
    zcent = geo.tip + (np.arange(32) + c_lo + 0.5) * dz
    best = np.full(n_so, -1, dtype=np.int64)
    best_val = np.full(n_so, -np.inf)
    for j, d in enumerate(deltas):
        top_c = int(kd[j]) - c_lo
        lo_c = top_c - nf
        m_fing = cells(lo_c, top_c)
        fing = (M & m_fing) != 0  # finger depth range
        ext = (M & cells(top_c, top_c + ne)) != 0  # virtual extension past the tips
        l_end, r_end, ok = _find_runs(fing, geo.b0, geo.gap_bins)
        ok &= fing[:, geo.b0]  # the seed itself (absent when the orientation is not used)
        if npf:  # object points in front of the palm (it spans nearly the whole window along b)
            ok &= ~((M & cells(lo_c - npf, lo_c)) != 0).any(axis=1)
        ok &= (r_end - l_end - 1) * geo.bw <= cfg.gripper.max_width_m  # extremes lie inside the end bins
        # object points past the tips where a finger would be: bins r+2 .. r+k+1 and l-k-1 .. l-2
        W = _window_any(np.concatenate([pad, ext, pad], axis=1), k)
        ok &= ~W[rows, r_end + 2 + (k + 2)] & ~W[rows, l_end - 1 - k + (k + 2)]
        # deepest occupied cell (the lowest set bit) of the finger range at the run's end bins
        rr, ll = np.clip(r_end, 1, nb - 1), np.clip(l_end, 0, nb - 2)
        ends = (M[rows, rr] | M[rows, rr - 1] | M[rows, ll] | M[rows, ll + 1]) & m_fing
        low = (ends & (~ends + np.uint32(1))).astype(np.float64)
        deep = 31 - (np.frexp(low)[1] - 1)
        reach = np.where(ends != 0, zcent[np.clip(deep, 0, 31)] - d, -np.inf)
        if table is not None:  # lowest corner of the finger and palm boxes above the plane
            h, an, bn, yn = table
            x_far = np.maximum(np.abs(geo.x_lo + (r_end + 1) * geo.bw), np.abs(geo.x_lo + l_end * geo.bw))
            x_far = x_far + cfg.extra_opening_m / 2 + g.finger_thickness_m
            fingers = h + d * an + np.minimum(geo.tip * an, -geo.flen * an) - x_far * bn - geo.half_f * yn
            z_base = -g.base_to_contact_m + g.palm_base_z_m
            palm = (
                h
                + d * an
                + np.minimum(z_base * an, -geo.flen * an)
                - g.palm_width_m / 2 * bn
                - g.palm_depth_m / 2 * yn
            )
            low = np.minimum(fingers, palm)
            if cfg.hand_envelope_m:  # the hand's envelope, centred between the run's ends
                hx, hy, z0, z1 = cfg.hand_envelope_m
                xc = np.abs(geo.x_lo + 0.5 * (r_end + 1 + l_end) * geo.bw)
                low = np.minimum(low, h + d * an + np.minimum(z0 * an, z1 * an) - (hx + xc) * bn - hy * yn)
            ok &= low >= cfg.table_inlier_m
        val = -np.maximum(0.0, -reach - 0.5 * cfg.max_contact_offset_m)
        better = ok & (val >= best_val)
        best[better] = j
        best_val[better] = val[better]
    return best


def _boxes_clear_of_plane(
    poses: NDArray[np.float64],
    widths: NDArray[np.float64],
    gripper: ParallelJawGripper,
    plane: SupportPlane,
    clearance_m: float,
    envelope_m: tuple[float, ...] = (),
) -> NDArray[np.bool_]:
    """True where every corner of the finger and palm boxes (and of the hand envelope, ``hand_envelope_m``) is at
    least ``clearance_m`` on the camera side of the plane."""
    boxes = gripper_boxes(gripper, widths)  # (N, 3, 2, 3)
    if envelope_m:
        hx, hy, z0, z1 = envelope_m
        c = gripper.base_to_contact_m
        env = np.broadcast_to(np.array([[-hx, -hy, c + z0], [hx, hy, c + z1]]), (boxes.shape[0], 1, 2, 3))
        boxes = np.concatenate([boxes, env], axis=1)
    sel = np.array([[i, j, k] for i in range(2) for j in range(2) for k in range(2)])
    corners = np.stack(
        [boxes[:, :, sel[:, 0], 0], boxes[:, :, sel[:, 1], 1], boxes[:, :, sel[:, 2], 2]], axis=-1
    )
    corners = corners.reshape(poses.shape[0], -1, 3)  # gripper frame
    cam = np.einsum("nij,nkj->nki", poses[:, :3, :3], corners) + poses[:, None, :3, 3]
    return (cam @ plane.normal + plane.offset_m).min(axis=1) >= clearance_m


def _silhouette_angle(
    ext: NDArray[np.float64], yc: NDArray[np.float64], tol: float = 0.0
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Angle between a jaw's silhouette across the pad and the pad (0 = parallel to the pad).

    Args:
        ext: (F, nb) extreme coordinate along ``b`` per bin across the pad (inf where empty).
        yc: (nb,) bin centres across the pad.

    The angle is the larger of ``atan(|slope|)`` of the least-squares line through the occupied
    bins (a tilted face) and the *peak angle*: how steeply the silhouette falls away on both
    sides of its highest bin (a vertex or an edge across the pad, e.g. a box squeezed along its
    diagonal, where a straight-line fit sees no slope).

    Returns:
        ``(angle (F,), coverage (F,))``: the angle (inf with fewer than two occupied bins) and
        the fraction of occupied bins.
    """
    m = np.isfinite(ext)
    cnt = m.sum(axis=1)
    w = m.astype(np.float64)
    e = np.where(m, ext, 0.0)
    sw = np.maximum(cnt, 1)
    ym = (w * yc).sum(axis=1) / sw
    xm = e.sum(axis=1) / sw
    dy = (yc[None, :] - ym[:, None]) * w
    sxy = (dy * (e - xm[:, None]) * w).sum(axis=1)
    syy = (dy * dy).sum(axis=1)
    slope = sxy / np.maximum(syy, 1e-12)
    # peak angle: for every bin, the fall from the highest bin per unit of lateral distance
    n_b = ext.shape[1]
    p = np.argmax(np.where(m, ext, -np.inf), axis=1)
    rows = np.arange(ext.shape[0])
    drop = ext[rows, p][:, None] - ext  # >= 0 where occupied, inf where empty
    dist = np.abs(yc[None, :] - yc[p][:, None])
    drop = np.maximum(np.where(m, drop, 0.0) - tol, 0.0)
    fall = np.where(m & (dist > 0), np.arctan2(drop, np.maximum(dist, 1e-12)), 0.0)
    left = np.where(np.arange(n_b)[None, :] < p[:, None], fall, 0.0).max(axis=1)
    right = np.where(np.arange(n_b)[None, :] > p[:, None], fall, 0.0).max(axis=1)
    ang = np.maximum(np.arctan(np.abs(slope)), np.minimum(left, right))
    # ... and the least-squares slopes from the highest bin outward, on each side (noise averages
    # out over the bins; a vertex rises toward its peak from both sides)
    idx = np.arange(n_b)[None, :]
    sides = []
    for side in (idx <= p[:, None], idx >= p[:, None]):
        ws = (m & side).astype(np.float64)
        cs = ws.sum(axis=1)
        ys = (ws * yc).sum(axis=1) / np.maximum(cs, 1)
        xs = (ws * e).sum(axis=1) / np.maximum(cs, 1)
        d = (yc[None, :] - ys[:, None]) * ws
        sides.append(
            np.where(
                cs >= 2, (d * (e - xs[:, None])).sum(axis=1) / np.maximum((d * d).sum(axis=1), 1e-12), 0.0
            )
        )
    s_l, s_r = sides[0], -sides[1]  # both positive for a vertex
    half = 0.5 * (yc[-1] - yc[0])
    vertex = (s_l > 0) & (s_r > 0) & (np.minimum(s_l, s_r) * half > 0.5 * tol)
    ang = np.maximum(ang, np.where(vertex, np.arctan(np.minimum(s_l, s_r)), 0.0))
    ang = np.where(cnt >= 2, ang, np.inf)
    return ang, cnt / n_b


def _contact_stats(
    normals: NDArray[np.float64],
    b_f: NDArray[np.float64],
    a_f: NDArray[np.float64],
    ray_f: NDArray[np.float64],
    pt: NDArray[np.int64],
    fr: NDArray[np.int64],
    z: NDArray[np.float64],
    mask: NDArray[np.bool_],
    n_f: int,
) -> tuple[NDArray[np.float64], ...]:
    """Per frame, over the masked entries (the points of one contact).

    Returns:
        ``(mean n . b, mean -n . a, mean -n . ray, deepest z, shallowest z)``, each (F,): how
        well the normals align with the closing direction, how much the surface faces the
        approaching gripper and the camera, and the depth range of the contact's points along
        ``a`` (0, 0, 0, -inf and inf without points).
    """
    f = fr[mask]
    n = normals[pt[mask]]
    cb = np.einsum("ei,ei->e", n, b_f[f])
    ca = -np.einsum("ei,ei->e", n, a_f[f])
    cr = -np.einsum("ei,ei->e", n, ray_f[f])
    c = np.maximum(np.bincount(f, minlength=n_f), 1)
    reach = np.full(n_f, -np.inf)
    np.maximum.at(reach, f, z[mask])

    def mean(w: NDArray[np.float64]) -> NDArray[np.float64]:
        return np.bincount(f, weights=w, minlength=n_f) / c

    top = np.full(n_f, np.inf)
    np.minimum.at(top, f, z[mask])
    return mean(cb), mean(ca), mean(cr), reach, top


def _refine_jaws(
    points: NDArray[np.float64],
    tree: cKDTree,
    contacts: NDArray[np.float64],
    approaches: NDArray[np.float64],
    baselines: NDArray[np.float64],
    widths: NDArray[np.float64],
    cfg: AntipodalConfig,
    iterations: int = REFINE_ITERATIONS,
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Re-place the jaws against the full-resolution cloud (the sweep saw one point per voxel).

    Points of the finger slab within reach of the fingers (``|x| <= w/2 + thickness`` from the
    jaws' centre, finger depth range) widen the opening so that the fingers sit beyond them, as
    long as the object still fits; otherwise the grasp is left as it is (and the collision check
    decides).

    Returns:
        ``(contacts (N, 3), widths (N,))``.
    """
    g = cfg.gripper
    half_f = g.finger_width_m / 2
    flen = g.base_to_contact_m - g.finger_base_z_m
    tip = g.finger_tip_z_m - g.base_to_contact_m
    # the ball around the middle of the fingers' depth range holding the finger slab
    radius = math.sqrt((g.max_width_m / 2 + g.finger_thickness_m) ** 2 + half_f**2 + ((flen + tip) / 2) ** 2)
    R = np.stack([baselines, np.cross(approaches, baselines), approaches], axis=2)  # columns b, a x b, a
    contacts, widths = contacts.copy(), widths.copy()
    for _ in range(iterations):
        mid = contacts + 0.5 * widths[:, None] * baselines
        ball = mid - 0.5 * (flen - tip) * approaches
        for ids, local, real in local_neighbourhoods(points, tree, ball, radius, mid, R):
            k, m, _ = local.shape
            cand = np.flatnonzero(real & (np.abs(local[..., 1]) <= half_f))  # the finger slab first
            owner = cand // m
            x, z = local.reshape(-1, 3)[cand, 0], local.reshape(-1, 3)[cand, 2]
            reach = 0.5 * widths[ids][owner] + g.finger_thickness_m
            sel_pts = (z >= -flen) & (z <= tip) & (np.abs(x) <= reach)
            owner, x = owner[sel_pts], x[sel_pts]
            lo = np.full(k, np.inf)
            hi = np.full(k, -np.inf)
            np.minimum.at(lo, owner, x)
            np.maximum.at(hi, owner, x)
            span = hi - lo
            fit = np.isfinite(span) & (span <= g.max_width_m - 2 * cfg.min_clearance_m)
            w_new = np.minimum(span + cfg.extra_opening_m, g.max_width_m)
            xc = 0.5 * (lo + hi)
            sel = ids[fit]
            contacts[sel] = mid[sel] + (xc[fit] - 0.5 * w_new[fit])[:, None] * baselines[sel]
            widths[sel] = w_new[fit]
    return contacts, widths


def _jaw_vertices(
    points: NDArray[np.float64],
    tree: cKDTree,
    contacts: NDArray[np.float64],
    approaches: NDArray[np.float64],
    baselines: NDArray[np.float64],
    widths: NDArray[np.float64],
    cfg: AntipodalConfig,
    tol_m: float,
) -> NDArray[np.float64]:
    """Per grasp, the worse of its jaws' vertices or tilts across the pad, on the dense cloud (0: none).

    For each jaw, the extreme (toward the jaw) of the points between the jaws in each of
    ``2 * contour_bins`` bins across the pad; a vertex (an edge across the pad: a box squeezed
    along its diagonal) rises toward its highest bin from both sides: the angle is the smaller
    of the two sides' least-squares slopes, where both rise by more than ``tol_m`` over half the
    pad. Jaws with fewer than 3 occupied bins on either side (a sparse cloud) are not judged.
    The tilt is ``atan`` of the partial slope across the pad of the plane through the points
    within 3 mm of the jaw's extreme, the depth along ``a`` held (at least 8 points). The sweep
    sees one point per voxel, too few to tell a vertex from a face.
    """
    g = cfg.gripper
    half_f = g.finger_width_m / 2
    flen = g.base_to_contact_m - g.finger_base_z_m
    tip = g.finger_tip_z_m - g.base_to_contact_m
    radius = math.sqrt((g.max_width_m / 2 + g.finger_thickness_m) ** 2 + half_f**2 + ((flen + tip) / 2) ** 2)
    R = np.stack([baselines, np.cross(approaches, baselines), approaches], axis=2)
    mid = contacts + 0.5 * widths[:, None] * baselines
    ball = mid - 0.5 * (flen - tip) * approaches
    nyb = 2 * cfg.contour_bins
    yc = (np.arange(nyb) + 0.5) * (2 * half_f / nyb) - half_f
    out = np.zeros(contacts.shape[0])
    for ids, local, real in local_neighbourhoods(points, tree, ball, radius, mid, R):
        k, m, _ = local.shape
        cand = np.flatnonzero(real & (np.abs(local[..., 1]) <= half_f))
        owner = cand // m
        p = local.reshape(-1, 3)[cand]
        x, y, z = p[:, 0], p[:, 1], p[:, 2]
        between = (z >= -flen) & (z <= tip) & (np.abs(x) <= 0.5 * widths[ids][owner])
        yb = np.clip(np.floor((y + half_f) / (2 * half_f / nyb)).astype(np.int64), 0, nyb - 1)
        worst = np.zeros(k)
        for side in (1.0, -1.0):
            sel = between & (side * x > 0)
            ext = np.full(k * nyb, -np.inf)
            np.maximum.at(ext, owner[sel] * nyb + yb[sel], side * x[sel])
            worst = np.maximum(worst, _vertex_slopes(ext.reshape(k, nyb), yc, tol_m))
            # the tilt across the pad at fixed depth: the partial slope of the points at the jaw
            top = np.full(k, -np.inf)
            np.maximum.at(top, owner[sel], side * x[sel])
            near = sel & (side * x >= top[owner] - 0.003)
            tilt = _partial_tilt(side * x, y, z, owner, near, k, min_count=8)
            worst = np.maximum(worst, tilt)
        out[ids] = worst
    return out


def _vertex_slopes(ext: NDArray[np.float64], yc: NDArray[np.float64], tol: float) -> NDArray[np.float64]:
    """Vertex angle of per-bin extremes ``ext`` (F, nb) (-inf: empty); see :func:`_jaw_vertices`."""
    m = np.isfinite(ext)
    n_b = ext.shape[1]
    p = np.argmax(np.where(m, ext, -np.inf), axis=1)
    idx = np.arange(n_b)[None, :]
    e = np.where(m, ext, 0.0)
    slopes, counts = [], []
    for side in (idx <= p[:, None], idx >= p[:, None]):
        w = (m & side).astype(np.float64)
        cnt = w.sum(axis=1)
        ym = (w * yc).sum(axis=1) / np.maximum(cnt, 1)
        xm = (w * e).sum(axis=1) / np.maximum(cnt, 1)
        d = (yc[None, :] - ym[:, None]) * w
        slopes.append((d * (e - xm[:, None])).sum(axis=1) / np.maximum((d * d).sum(axis=1), 1e-12))
        counts.append(cnt)
    s_l, s_r = slopes[0], -slopes[1]
    half = 0.5 * (yc[-1] - yc[0])
    vertex = (counts[0] >= 3) & (counts[1] >= 3) & (s_l > 0) & (s_r > 0) & (np.minimum(s_l, s_r) * half > tol)
    return np.where(vertex, np.arctan(np.minimum(s_l, s_r)), 0.0)


def _partial_tilt(
    x: NDArray[np.float64],
    y: NDArray[np.float64],
    z: NDArray[np.float64],
    fr: NDArray[np.int64],
    mask: NDArray[np.bool_],
    n_f: int,
    min_count: int = 5,
) -> NDArray[np.float64]:
    """Per frame, ``atan(|s_y|)`` of the least-squares plane ``x = c + s_y y + s_z z`` of the masked entries (0 if ill-posed)."""
    f = fr[mask]
    X = np.stack([x[mask], y[mask], z[mask]], axis=1)
    cnt = np.bincount(f, minlength=n_f).astype(np.float64)
    c = np.maximum(cnt, 1.0)
    mu = np.stack([np.bincount(f, weights=X[:, i], minlength=n_f) for i in range(3)], axis=1) / c[:, None]
    d = X - mu[f]

    def cov(i: int, j: int) -> NDArray[np.float64]:
        return np.bincount(f, weights=d[:, i] * d[:, j], minlength=n_f) / c

    syy, szz, syz, sxy, sxz = cov(1, 1), cov(2, 2), cov(1, 2), cov(0, 1), cov(0, 2)
    det = syy * szz - syz * syz
    ok = (cnt >= min_count) & (det > 1e-14) & (syy > (0.002) ** 2)
    s_y = np.where(ok, (sxy * szz - sxz * syz) / np.where(ok, det, 1.0), 0.0)
    return np.arctan(np.abs(s_y))


def _mean_of(
    values: NDArray[np.float64],
    pt: NDArray[np.int64],
    fr: NDArray[np.int64],
    mask: NDArray[np.bool_],
    n_f: int,
) -> NDArray[np.float64]:
    """Per frame, the mean of ``values[pt]`` over the masked entries (inf where none)."""
    f = fr[mask]
    c = np.bincount(f, minlength=n_f)
    tot = np.bincount(f, weights=values[pt[mask]], minlength=n_f)
    return np.where(c > 0, tot / np.maximum(c, 1), np.inf)


def _cone_angle(
    normals: NDArray[np.float64],
    pt: NDArray[np.int64],
    fr: NDArray[np.int64],
    mask: NDArray[np.bool_],
    n_f: int,
    axis_f: NDArray[np.float64],
    a_f: NDArray[np.float64],
    tangent: NDArray[np.bool_],
) -> NDArray[np.float64]:
    """Per frame, angle between the mean normal of the masked entries and ``axis_f`` (inf if none).

    Where ``tangent``, the mean normal's component along ``a_f`` (a unit direction per frame) is
    removed first.
    """
    f, n = fr[mask], normals[pt[mask]]
    m = np.stack([np.bincount(f, weights=n[:, i], minlength=n_f) for i in range(3)], axis=1)
    m = m - np.where(tangent, np.einsum("fi,fi->f", m, a_f), 0.0)[:, None] * a_f
    norm = np.linalg.norm(m, axis=1)
    cos = np.einsum("fi,fi->f", m, axis_f) / np.maximum(norm, 1e-300)
    return np.where(norm > 0, np.arccos(np.clip(cos, -1.0, 1.0)), np.inf)


def _normal_agreement(
    normals: NDArray[np.float64],
    pt: NDArray[np.int64],
    fr: NDArray[np.int64],
    mask_a: NDArray[np.bool_],
    mask_b: NDArray[np.bool_],
    n_f: int,
) -> NDArray[np.float64]:
    """Per frame, cosine between the mean normals of two sets of entries (-1 where either is empty)."""

    def mean_normal(mask: NDArray[np.bool_]) -> NDArray[np.float64]:
        f, n = fr[mask], normals[pt[mask]]
        return np.stack([np.bincount(f, weights=n[:, i], minlength=n_f) for i in range(3)], axis=1)

    ma, mb = mean_normal(mask_a), mean_normal(mask_b)
    na, nb = np.linalg.norm(ma, axis=1), np.linalg.norm(mb, axis=1)
    ok = (na > 0) & (nb > 0)
    return np.where(ok, np.einsum("fi,fi->f", ma, mb) / np.maximum(na * nb, 1e-300), -1.0)


def _depth_extent(
    z: NDArray[np.float64], mask: NDArray[np.bool_], starts: NDArray[np.int64]
) -> NDArray[np.float64]:
    """Per frame (entries grouped by frame from ``starts``), the range of ``z`` over the masked entries (-inf if none)."""
    hi = np.maximum.reduceat(np.where(mask, z, -np.inf), starts)
    lo = np.minimum.reduceat(np.where(mask, z, np.inf), starts)
    return hi - lo


def _poses(
    contacts: NDArray[np.float64],
    approaches: NDArray[np.float64],
    baselines: NDArray[np.float64],
    widths: NDArray[np.float64],
    base_to_contact_m: float,
) -> NDArray[np.float64]:
    """(N, 4, 4) gripper-base poses, columns ``[b, a x b, a]`` (DESIGN.md §2)."""
    n = contacts.shape[0]
    T = np.tile(np.eye(4), (n, 1, 1))
    T[:, :3, 0] = baselines
    T[:, :3, 1] = np.cross(approaches, baselines)
    T[:, :3, 2] = approaches
    T[:, :3, 3] = contacts + 0.5 * widths[:, None] * baselines - base_to_contact_m * approaches
    return T


@GRASP.register(
    "antipodal",
    config=AntipodalConfig,
    summary="analytic antipodal parallel-jaw grasps (normals, friction cone, jaw sweep, box collisions); no weights",
)
def _make_antipodal(cfg: AntipodalConfig) -> AntipodalGraspGenerator:
    return AntipodalGraspGenerator(cfg)
