"""The IIT Hannes hand: 2R wrist kinematics, grasp -> pre-shape mapping, command limits.

Sources: the paper's Methods, "Mapping grasp candidates to the Hannes hand"; the authors'
``src/utils/hannes.py`` and ``src/yarp-app/configs/default.yaml``; the hand's place in the pipeline is in
``docs/design.md``. Radians and metres inside; degrees and integer command units only at the command
boundary (``wps_deg``, ``wps_cmd``).

Modules, by concern:

* :mod:`~byogg.hand.hannes.config`: :class:`HannesConfig`, every parameter (flat, validated);
* :mod:`~byogg.hand.hannes.kinematics`: :class:`HannesKinematics`, the wrist and camera frames, Jacobians;
* :mod:`~byogg.hand.hannes.limits`: :class:`HannesLimits` and the command maps, :func:`clamp_command`;
* :mod:`~byogg.hand.hannes.frames`: the camera and grasp rotations a plan starts from;
* :mod:`~byogg.hand.hannes.rules`: the mapping rules as pure functions (right-hand fold, always pinch,
  the choice between a grasp and its flip, which grasps are executable as planned);
* :mod:`~byogg.hand.hannes.plans`: the wrist plans (``camera``: the paper's IK; ``forearm_swing``) and
  :class:`HannesMapping`, what a plan decided;
* :mod:`~byogg.hand.hannes.hand`: :class:`HannesHand`, the orchestrator (registered as ``hannes``).
"""

from byogg.hand.hannes.config import ALTERNATIVE_RULES, ROUNDING_RULES, WRIST_PLANS, HannesConfig
from byogg.hand.hannes.hand import HannesHand
from byogg.hand.hannes.kinematics import HannesKinematics, adjoint, rotation_from_intrinsic_euler_zyx_deg
from byogg.hand.hannes.limits import HannesLimits, clamp_command
from byogg.hand.hannes.plans import ForearmPlans, HannesMapping, forearm_plans

__all__ = [
    "ALTERNATIVE_RULES",
    "ROUNDING_RULES",
    "WRIST_PLANS",
    "ForearmPlans",
    "HannesConfig",
    "HannesHand",
    "HannesKinematics",
    "HannesLimits",
    "HannesMapping",
    "adjoint",
    "clamp_command",
    "forearm_plans",
    "rotation_from_intrinsic_euler_zyx_deg",
]
