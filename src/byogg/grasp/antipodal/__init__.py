"""``antipodal``: an analytic single-view parallel-jaw grasp generator (no learned weights).

It returns grasps in the Contact-GraspNet representation, a drop-in for a learned generator
and the default of every user without a GPU. Given a camera-frame cloud it finds the support
plane and the objects on it (:mod:`.scene`), completes the objects' hidden backs by their
symmetry about a vertical axis (:mod:`byogg.grasp.surface`), seeds gripper frames on them
(:mod:`.frames`), sweeps the jaws along each frame's closing direction (:mod:`.sweep`), checks
the contacts against the friction cone (:mod:`.contacts`), scores the grasps
(:mod:`.score`, where the formula is), checks the box gripper against the support plane and
the cloud (:mod:`.collisions`) and selects as Contact-GraspNet does (:mod:`.selection`);
:mod:`.generator` runs these steps and :mod:`.config` holds every parameter.

CONVENTIONS: the cloud is in the camera frame (OpenCV: x right, y down, z forward), the camera
centre at the origin, metres, radians. A grasp is ``(c, a, b, w, score)``: ``a`` approach
(gripper base -> object), ``b`` baseline (closing direction, ``a . b = 0``), ``w`` opening,
``c`` the contact point of the first jaw, the one on the observed surface (the far jaw may
close on a completed, hidden back). ``b`` points from ``c`` across the object to the other
jaw, the jaws are centred on ``c + (w/2) b`` and the gripper base is at
``c + (w/2) b - 0.1034 a`` (pose columns ``[b, a x b, a]``). ``c`` lies on the contact line at
the inner face of the first jaw, ``(w - object width) / 2`` outside the surface (2.5 mm with
the default extra opening), so that the pose centres the jaws on the object.

Everything random (RANSAC, seeds, baseline phases) comes from the ``rng`` passed to
:meth:`AntipodalGraspGenerator.generate`; the result is deterministic given it.

Limitations: one view; the hidden back of an object is a hypothesis (objects without the
half-turn symmetry are completed only where their slices look symmetric, or not at all);
objects thinner than ``table_clearance_m`` are taken as table; objects off the support's
footprint, or in a scene without a support, are only obstacles; the collision model is three
boxes (a larger hand is kept off the table with ``hand_envelope_m``).
"""

from byogg.grasp.antipodal.config import APPROACH_KINDS, AntipodalConfig
from byogg.grasp.antipodal.generator import AntipodalGraspGenerator
from byogg.grasp.antipodal.selection import select_grasps
from byogg.grasp.base import GRASP

__all__ = ["AntipodalConfig", "AntipodalGraspGenerator", "select_grasps", "APPROACH_KINDS"]


@GRASP.register(
    "antipodal",
    config=AntipodalConfig,
    summary="analytic antipodal parallel-jaw grasps (normals, friction cone, jaw sweep, box collisions); no weights",
)
def _make_antipodal(cfg: AntipodalConfig) -> AntipodalGraspGenerator:
    return AntipodalGraspGenerator(cfg)
