"""``anchored`` odometry: KLT tracks anchored to the metric depth D0 of F0, pose by PnP.

The embedded, CPU-only odometer. It is metric by construction: its 3D points lie on the surface
of D0 (the metric depth of the reference frame F0), or on a frame's own depth (``frame_depth``),
or were triangulated between poses that rest on such points, so no scale has to be recovered.
Its parts:

- :mod:`~byogg.odometry.anchored.config`: :class:`AnchoredConfig`, every threshold;
- :mod:`~byogg.odometry.anchored.tracking`: corners spread over a grid, KLT checked backward;
- :mod:`~byogg.odometry.anchored.pose`: projection, per-point tolerance, PnP-RANSAC and LM;
- :mod:`~byogg.odometry.anchored.surface`: D0 as a surface, the ray cast that anchors new pixels;
- :mod:`~byogg.odometry.anchored.keyframes`: when to add features and which;
- :mod:`~byogg.odometry.anchored.candidates`: corners without depth, triangulated once they show parallax;
- :mod:`~byogg.odometry.anchored.motion`: the constant-velocity prior, in capture time;
- :mod:`~byogg.odometry.anchored.icp`: with ``frame_depth``, point-to-plane ICP when the image gives no pose;
- :mod:`~byogg.odometry.anchored.relocalise`: the keyframe map (ORB descriptors of anchored points):
  re-acquisition after a loss and re-observation of known points;
- :mod:`~byogg.odometry.anchored.budget`: the per-frame time budget (which upkeep waits for a later frame);
- :mod:`~byogg.odometry.anchored.odometer`: :class:`AnchoredOdometry`, the per-frame steps.

Frames: world = camera frame of F0 (``T_world_cam`` of F0 is the identity); poses are
``T_world_cam`` (see :mod:`byogg.geometry.se3`), pixels ``(u, v) = (column, row)``.
"""

from byogg.odometry.anchored.config import AnchoredConfig
from byogg.odometry.anchored.odometer import AnchoredOdometry, AnchoredStats
from byogg.odometry.base import ODOMETRY

__all__ = ["AnchoredConfig", "AnchoredOdometry", "AnchoredStats"]


@ODOMETRY.register(
    "anchored",
    config=AnchoredConfig,
    summary="embedded CPU odometry: KLT tracks anchored to D0's metric depth, pose by PnP-RANSAC (metric by construction)",
)
def _make_anchored(cfg: AnchoredConfig) -> AnchoredOdometry:
    return AnchoredOdometry(cfg)
