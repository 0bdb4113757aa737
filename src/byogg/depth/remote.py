"""The ``remote`` depth estimator: D0 from a perception node's depth estimator (``byogg node perception``).

The frame travels with its intrinsics and its sensor depth (if any): raw, or compressed (``image_encoding``
``png`` (lossless) or ``jpeg``; ``depth_encoding`` ``mm`` or ``png``: millimetre steps, as a depth sensor gives
them).
No reply within ``timeout_s`` is no depth (a depth map without a valid pixel, so no grasps either;
:attr:`RemoteDepthEstimator.status` says so); the rest is :mod:`byogg.net.remote`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from byogg.depth.base import DEPTH
from byogg.net.codec import DEPTH_ENCODINGS, IMAGE_ENCODINGS
from byogg.net.keys import PERCEPTION_DEPTH
from byogg.net.link import PerceptionLink, RemoteError
from byogg.net.messages import DepthReply, DepthRequest
from byogg.net.remote import RemoteConfig, RemoteStage
from byogg.net.wire import Limits
from byogg.types import DepthMap, RgbFrame
from byogg.validate import check_int, check_one_of

__all__ = ["RemoteDepthConfig", "RemoteDepthEstimator"]


@dataclass(frozen=True)
class RemoteDepthConfig(RemoteConfig):
    """The perception node's endpoints, the time budget (:class:`byogg.net.remote.RemoteConfig`) and how the frame
    travels.

    Attributes:
        image_encoding: ``raw``, ``png`` (lossless) or ``jpeg`` (lossy: a learned depth sees the change).
        depth_encoding: the sensor depth and D0: ``raw`` (float32), ``mm`` (uint16 millimetres) or ``png`` (the
            millimetres compressed); ``mm`` and ``png`` round to the millimetre (exact for a depth sensor's).
        jpeg_quality: 1-100, for ``jpeg``.
    """

    image_encoding: str = "raw"
    depth_encoding: str = "raw"
    jpeg_quality: int = 90

    def __post_init__(self) -> None:
        super().__post_init__()
        check_one_of("depth.remote.image_encoding", self.image_encoding, IMAGE_ENCODINGS)
        check_one_of("depth.remote.depth_encoding", self.depth_encoding, DEPTH_ENCODINGS)
        check_int("depth.remote.jpeg_quality", self.jpeg_quality, min_value=1, max_value=100)


class RemoteDepthEstimator(RemoteStage):
    """D0 from a perception node; :attr:`status` is the last call's outcome (``ok``, ``timeout: ...``)."""

    def __init__(self, cfg: RemoteDepthConfig | None = None, *, link: PerceptionLink | None = None,
                 limits: Limits | None = None) -> None:
        super().__init__(cfg or RemoteDepthConfig(), PERCEPTION_DEPTH, link)
        self.limits = limits or Limits()

    def predict(self, frame: RgbFrame) -> DepthMap:
        """D0 of ``frame`` (its size and intrinsics).

        Raises:
            PerceptionLostError: no perception node alive.
            RemoteError: the node's estimator raised (a frame without the sensor depth it needs, ...).
        """
        c = self.cfg
        reply = self.call(
            lambda rid: DepthRequest(rid, frame, c.image_encoding, c.depth_encoding, c.jpeg_quality).to_bytes(),
            lambda b: DepthReply.from_bytes(b, self.limits))
        K = frame.intrinsics
        if reply is None:
            shape = (K.height_px, K.width_px)
            return DepthMap(depth_m=np.zeros(shape, np.float32), valid_mask=np.zeros(shape, bool), intrinsics=K)
        assert reply.depth is not None  # an "ok" reply carries it (checked)
        if reply.depth.intrinsics != K:  # the node answered for another camera: its error
            self.status = "error: the reply's intrinsics are not the frame's"
            raise RemoteError(f"{self.service}: the reply's intrinsics {reply.depth.intrinsics} are not the "
                              f"frame's {K}")
        return reply.depth


@DEPTH.register("remote", config=RemoteDepthConfig, extra="net", requires=("zenoh",),
                summary="D0 of a perception node (byogg node perception) over zenoh, on a time budget")
def _make_remote(cfg: RemoteDepthConfig) -> RemoteDepthEstimator:
    return RemoteDepthEstimator(cfg)
