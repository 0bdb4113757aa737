"""The built-in components, registered: the one place that knows every registry.

Importing a stage package registers its components (``@DEPTH.register(...)`` and so on); heavy
dependencies (torch, mujoco) load only inside the factories, so this import stays light.
"""

from __future__ import annotations

import byogg.cogload
import byogg.control
import byogg.depth
import byogg.grasp
import byogg.hand
import byogg.hw
import byogg.hw.tobii_glasses
import byogg.odometry
from byogg.cogload.ivt import FIXATION_FILTER
from byogg.control import TRIGGER
from byogg.depth.base import DEPTH
from byogg.grasp.base import GRASP
from byogg.hand.base import HAND
from byogg.hw.base import PROSTHESIS
from byogg.hw.tobii_glasses import GAZE_RECORDER
from byogg.odometry.base import ODOMETRY
from byogg.registry import Registry

__all__ = ["all_registries", "registries"]

_STAGE_PACKAGES = (  # imported for their registrations
    byogg.cogload,
    byogg.control,
    byogg.depth,
    byogg.grasp,
    byogg.hand,
    byogg.hw,
    byogg.hw.tobii_glasses,
    byogg.odometry,
)


def registries() -> dict[str, Registry]:
    """The pipeline's stages: stage name -> registry, with the built-ins registered."""
    return {"depth": DEPTH, "grasps": GRASP, "odometry": ODOMETRY, "hand": HAND}


def all_registries() -> dict[str, Registry]:
    """Every registry of byogg: the pipeline's stages, the EMG start trigger, the prosthesis drivers,
    the gaze recorders and the fixation filters (registry name -> registry)."""
    return {
        **registries(),
        "trigger": TRIGGER,
        "prosthesis": PROSTHESIS,
        "gaze_recorder": GAZE_RECORDER,
        "fixation_filter": FIXATION_FILTER,
    }
