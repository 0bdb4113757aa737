"""Hand stage interface: a grasp in the F0 frame + current camera pose -> hand command.

:class:`HandModel` is all the pipeline and the simulated trials need. :class:`PlanningHandModel` is an
optional capability on top (checked with ``isinstance``): a hand that also reports the plan behind a
command (the IK result, so a simulation can move the wrist along it) and which grasps it executes as
planned (so the selection can prefer them). A hand without it still works; the callers document how
they degrade.
"""

from __future__ import annotations

from typing import Protocol, runtime_checkable

import numpy as np
from numpy.typing import NDArray

from byogg.registry import Registry
from byogg.types import Grasp, GraspSet, HandCommand, IKResult

__all__ = ["HAND", "HandModel", "HandPlan", "PlanningHandModel"]


@runtime_checkable
class HandModel(Protocol):
    """Kinematic model of a prosthesis and the grasp -> pre-shape mapping."""

    def home(self) -> HandCommand:
        """The home (rest) command."""
        ...

    def map_grasp(self, grasp: Grasp, T_world_cam: NDArray[np.float64]) -> HandCommand:
        """Pre-shape for ``grasp`` (world = F0 frame) seen from camera pose ``T_world_cam``.

        The returned command is always inside the joint limits.
        """
        ...


class HandPlan(Protocol):
    """What a planning hand decided for one grasp: the command and the IK behind it."""

    @property
    def command(self) -> HandCommand:
        """The command :meth:`HandModel.map_grasp` returns (inside the limits)."""
        ...

    @property
    def ik(self) -> IKResult | None:
        """The wrist IK result (``q_rad`` in radians), None when the input was unusable."""
        ...


@runtime_checkable
class PlanningHandModel(HandModel, Protocol):
    """A :class:`HandModel` that also exposes its plan and which grasps it executes as planned."""

    def solve(
        self, grasp: Grasp, T_world_cam: NDArray[np.float64], q_current_rad: NDArray[np.float64] | None = None
    ) -> HandPlan:
        """:meth:`map_grasp` with the plan behind it; ``q_current_rad`` (n,) is the wrist's present state."""
        ...

    def executable_mask(self, grasps: GraspSet, T_world_cam: NDArray[np.float64]) -> NDArray[np.bool_]:
        """(N,) bool: the grasps of ``grasps`` (world = F0) the hand executes as planned from ``T_world_cam``."""
        ...


HAND: Registry[HandModel] = Registry("hand")
