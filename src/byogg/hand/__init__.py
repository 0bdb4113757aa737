"""Hand stage: the chosen grasp + current camera pose -> a prosthesis pre-shape command.

Importing this package registers ``hannes`` in :data:`HAND`.
"""

from byogg.hand import hannes as _hannes  # noqa: F401  (registers "hannes")
from byogg.hand.base import HAND, HandModel, HandPlan, PlanningHandModel
from byogg.hand.hannes import HannesConfig, HannesHand, HannesKinematics, HannesLimits, HannesMapping
from byogg.hand.ik import OrientationIKConfig, OrientationIKResult, solve_orientation

__all__ = [
    "HAND",
    "HandModel",
    "HandPlan",
    "HannesConfig",
    "HannesHand",
    "HannesKinematics",
    "HannesLimits",
    "HannesMapping",
    "OrientationIKConfig",
    "OrientationIKResult",
    "PlanningHandModel",
    "solve_orientation",
]
