"""Depth stage: metric depth D0 for the reference frame."""

from byogg.depth import constant as _constant  # noqa: F401  (registers "constant")
from byogg.depth import depth_anything_v2 as _depth_anything_v2  # noqa: F401  (registers "depth_anything_v2")
from byogg.depth import dinov2_dpt as _dinov2_dpt  # noqa: F401  (registers "dinov2_dpt"; torch only when created)
from byogg.depth import remote as _remote  # noqa: F401  (registers "remote"; zenoh only when created)
from byogg.depth import sensor as _sensor  # noqa: F401  (registers "sensor")
from byogg.depth import tiny as _tiny  # noqa: F401  (registers "tiny")
from byogg.depth.base import DEPTH, DepthEstimator

__all__ = ["DEPTH", "DepthEstimator"]
