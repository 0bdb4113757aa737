"""Surface analysis of a camera-frame point cloud: normals, planes, objects, hidden backs.

Pure numpy/scipy helpers of the analytic grasp generator, by concern:

- :mod:`~byogg.grasp.surface.points`: PCA normals, Euclidean clusters, voxel and
  farthest-point subsampling;
- :mod:`~byogg.grasp.surface.planes`: the support plane and other large planes, with their
  patches and footprints (:func:`find_planes`);
- :mod:`~byogg.grasp.surface.completion`: objects' hidden backs by their symmetry about a
  vertical axis (:func:`symmetric_completion`);
- :mod:`~byogg.grasp.surface.visibility`: the field of view and free-space tests against what
  the camera saw (:class:`DepthBuffer`).

CONVENTIONS: camera frame OpenCV (x right, y down, z forward), the camera centre at the origin,
metres. Normals are unit vectors oriented toward the camera (``n . (0 - p) >= 0``), outward on
visible surfaces.

(These live in the grasp stage because stages do not import each other.)
"""

from byogg.grasp.surface.completion import symmetric_completion
from byogg.grasp.surface.planes import PlanePatch, SupportPlane, find_planes, fit_support_plane, plane_patch
from byogg.grasp.surface.points import (
    connected_components,
    estimate_normals,
    farthest_point_indices,
    voxel_groups,
    voxel_representatives,
    warm_imports,
)
from byogg.grasp.surface.visibility import DepthBuffer, field_of_view, near_view_edge, observed_free_space

__all__ = [
    "warm_imports",
    "estimate_normals",
    "SupportPlane",
    "fit_support_plane",
    "PlanePatch",
    "plane_patch",
    "find_planes",
    "connected_components",
    "symmetric_completion",
    "observed_free_space",
    "DepthBuffer",
    "field_of_view",
    "near_view_edge",
    "voxel_representatives",
    "voxel_groups",
    "farthest_point_indices",
]
