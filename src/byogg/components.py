"""The built-in components of every stage, registered: the one place that knows all stages.

Importing a stage package registers its components (``@DEPTH.register(...)`` and so on); heavy
dependencies (torch, mujoco) load only inside the factories, so this import stays light.
"""

from __future__ import annotations

import byogg.depth
import byogg.grasp
import byogg.hand
import byogg.odometry
from byogg.depth.base import DEPTH
from byogg.grasp.base import GRASP
from byogg.hand.base import HAND
from byogg.odometry.base import ODOMETRY
from byogg.registry import Registry

__all__ = ["registries"]

_STAGE_PACKAGES = (byogg.depth, byogg.grasp, byogg.hand, byogg.odometry)  # imported for their registrations


def registries() -> dict[str, Registry]:
    """Stage name -> registry, with the built-ins registered."""
    return {"depth": DEPTH, "grasps": GRASP, "odometry": ODOMETRY, "hand": HAND}
