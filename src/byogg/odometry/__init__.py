"""Odometry stage: the camera pose of every frame from F0 on, metric, world = F0's camera frame.

Registered components: ``anchored`` (embedded: KLT tracks anchored to D0, pose by PnP) and
``dpvo`` (DPVO in pure PyTorch, ``torch`` extra).
:func:`metric_scale_from_patches` is the paper's scale operator for up-to-scale learned
odometry (DPVO).
"""

from byogg.odometry import anchored as _anchored  # noqa: F401  (registers "anchored")
from byogg.odometry import dpvo as _dpvo  # noqa: F401  (registers "dpvo")
from byogg.odometry.anchored import AnchoredConfig, AnchoredOdometry, AnchoredStats
from byogg.odometry.base import ODOMETRY, Odometry
from byogg.odometry.scale import metric_scale_from_patches, pool_depth

__all__ = [
    "ODOMETRY",
    "Odometry",
    "AnchoredConfig",
    "AnchoredOdometry",
    "AnchoredStats",
    "metric_scale_from_patches",
    "pool_depth",
]
