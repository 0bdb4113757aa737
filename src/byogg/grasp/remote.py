"""The ``remote`` grasp generator: the grasps of a perception node's generator (``byogg node perception``).

The cloud goes to the node with the random generator's state, and the state after the node's generator comes
back into ``rng``: a remote generator draws the same numbers a local one would, so a pipeline with ``remote``
grasps makes the same decisions as with the node's generator in process. No reply within ``timeout_s`` is no
grasps (:attr:`RemoteGraspGenerator.status` says so); the rest is :mod:`byogg.net.remote`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from byogg.grasp.base import GRASP
from byogg.net.keys import PERCEPTION_GRASPS
from byogg.net.link import PerceptionLink
from byogg.net.messages import GraspReply, GraspRequest, rng_state
from byogg.net.remote import RemoteConfig, RemoteStage
from byogg.net.wire import Limits
from byogg.types import GraspSet, PointCloud

__all__ = ["RemoteGraspsConfig", "RemoteGraspGenerator"]


@dataclass(frozen=True)
class RemoteGraspsConfig(RemoteConfig):
    """The perception node's endpoints and the time budget (:class:`byogg.net.remote.RemoteConfig`)."""


class RemoteGraspGenerator(RemoteStage):
    """Grasps from a perception node; :attr:`status` is the last call's outcome (``ok``, ``timeout: ...``)."""

    def __init__(self, cfg: RemoteGraspsConfig | None = None, *, link: PerceptionLink | None = None,
                 limits: Limits | None = None) -> None:
        super().__init__(cfg or RemoteGraspsConfig(), PERCEPTION_GRASPS, link)
        self.limits = limits or Limits()

    def generate(self, cloud: PointCloud, *, rng: np.random.Generator) -> GraspSet:
        """Grasps on ``cloud`` (its camera frame); ``rng`` moves on as the node's generator drew from it.

        Raises:
            PerceptionLostError: no perception node alive.
            RemoteError: the node's generator raised.
        """
        if not len(cloud):  # nothing to ask about
            return GraspSet.empty()
        state = rng_state(rng)
        reply = self.call(lambda rid: GraspRequest(rid, cloud, state).to_bytes(),
                          lambda b: GraspReply.from_bytes(b, self.limits))
        if reply is None:
            return GraspSet.empty()
        assert reply.grasps is not None and reply.rng is not None  # an "ok" reply carries them (checked)
        if "pcg64" in state and "pcg64" in reply.rng:
            st = reply.rng["pcg64"]
            rng.bit_generator.state = {"bit_generator": "PCG64", "state": {"state": st["state"], "inc": st["inc"]},
                                       "has_uint32": st["has_uint32"], "uinteger": st["uinteger"]}
        return reply.grasps


@GRASP.register("remote", config=RemoteGraspsConfig, extra="net", requires=("zenoh",),
                summary="the grasps of a perception node (byogg node perception) over zenoh, on a time budget")
def _make_remote(cfg: RemoteGraspsConfig) -> RemoteGraspGenerator:
    return RemoteGraspGenerator(cfg)
