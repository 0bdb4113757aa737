"""A simulated user's reach: eye-in-hand camera trajectories towards a grasp region.

Frames and units: metres, radians, column vectors, ``T_a_b`` maps b to a
(:mod:`byogg.geometry.se3`). Camera frames are OpenCV (x right, y down, z forward). The
planner works in the MuJoCo world of a scene (z up); the sequence writer re-expresses the
poses in the camera frame of frame 0, so that pose 0 is the identity.

The reach (:func:`sample_trajectory`):

* **path**: a quadratic Bezier curve from the start position ``c0`` (0.35-0.7 m from the
  target, looking slightly down at it) to the end position ``c_end`` = contact point minus
  ``standoff`` along the approach direction ``a``; the curve's last tangent is ``a``, so the
  hand arrives along the approach axis;
* **timing**: a minimum-jerk profile ``s(tau) = 10 tau^3 - 15 tau^4 + 6 tau^5`` (slow start,
  slow end) under a random monotone time warp (variable speed), followed by a few
  nearly still *hold* frames at the end (the distance trigger gets frames to fire);
* **orientation**: the optical axis looks at the aim point (plus a small offset that fades
  out), so the target is centred at the start and the axis equals ``a`` at the end; the
  wrist rotates about the optical axis during the reach (a minimum-jerk roll);
* **disturbances**: a lateral drift that vanishes at both ends, and physiological tremor
  (6-11 Hz sinusoids, sub-millimetre, a fraction of a degree).

:func:`plan_approach` draws a reach and rejects (re-draws) it unless it looks like what a
user does (:attr:`ApproachPlan.params` ``["planning"]`` and :class:`PlanStats` count the
draws and the reasons of the rejections):

* the contact point lies on the target (the first surface along the approach ray) and the
  hand corridor in front of it is free (ray casts);
* **clearance**: every camera position keeps ``object_clearance_m`` (0.10 m) from every
  *other* object's oriented bounding box (object frame, ``dims_m``: a conservative bound
  on the distance to the surface), except in the final part of the reach, the positions
  within ``final_approach_m`` (0.12 m) of the contact point. The pipeline ends the approach
  on the grasp whose centre is nearest to the camera; a path that grazes another object
  would end on that object, which a real user reaching for the target never does;
* **the hand fits**: along some direction across the approach, the target's section just
  behind the contact point is at most ``max_closing_width_m`` wide and no other surface
  (object or table) is within a finger's reach of it (:func:`closing_width_m`);
* the whole path (every frame, tremor included) stays ``min_height_m`` above the table
  and ray casts between its samples hit no surface;
* **visibility**: the target is in line of sight at the start, and along the reach no more
  than ``max_target_occluded`` of its surface (area-uniform samples, ray casts from the
  camera) is hidden behind other objects at any of ``occlusion_check_frames`` frames.

The checks use no random numbers, so the same generator state gives the same plan.

Planner versions (:data:`PLANNER_VERSION`, written into ``params["planner_version"]``, meta.json
``approach``): 1 checks the approach ray, the hand corridor, the path's height above the table, its
free segments and the target in view at the start; 2 adds the clearance,
table-margin and occlusion checks (with ``min_height_m`` 0.03 m and ``max_tries`` 80); 3 adds the
closing-width check (``max_closing_width_m``). A version that rejects a draw an earlier one kept
plans a different reach for that seed, and so writes a different sequence.

Modules: :mod:`~byogg.sim.approach.config` (:class:`ApproachConfig`, :class:`ApproachPlan`,
:class:`PlanStats`), :mod:`~byogg.sim.approach.trajectory` (:func:`sample_trajectory`),
:mod:`~byogg.sim.approach.checks` (the geometric checks), :mod:`~byogg.sim.approach.planner`
(:func:`plan_approach`).
"""

from byogg.sim.approach.checks import (
    box_distance_m,
    closing_width_m,
    object_boxes_mj,
    path_clearance_m,
    target_occlusion,
    target_surface_samples,
)
from byogg.sim.approach.config import PLANNER_VERSION, ApproachConfig, ApproachPlan, PlanStats
from byogg.sim.approach.planner import plan_approach
from byogg.sim.approach.trajectory import look_rotation, sample_trajectory

__all__ = [
    "PLANNER_VERSION",
    "ApproachConfig",
    "ApproachPlan",
    "PlanStats",
    "closing_width_m",
    "look_rotation",
    "sample_trajectory",
    "plan_approach",
    "box_distance_m",
    "object_boxes_mj",
    "path_clearance_m",
    "target_surface_samples",
    "target_occlusion",
]
