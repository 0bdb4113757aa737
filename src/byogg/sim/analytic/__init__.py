"""A tiny analytic ray-caster for ground-truth RGB-D: textured planes, spheres, boxes, cylinders.

Used by tests and benchmarks that need exact depth and exact camera poses (odometry, the
end-to-end ``byogg run`` tests). Pure numpy, one ray per pixel, no shadows, Lambertian
shading under a fixed directional light.

* :mod:`~byogg.sim.analytic.texture`: procedural, mip-mapped texture tiles (:class:`Texture`).
* :mod:`~byogg.sim.analytic.primitives`: the surfaces (:class:`Plane`, :class:`Sphere`,
  :class:`Box`, :class:`Cylinder`) and the :class:`Scene` that lists them.
* :mod:`~byogg.sim.analytic.raycast`: the renderer (:func:`render`, :func:`render_sequence`)
  and single rays (:func:`cast_ray`).
* :mod:`~byogg.sim.analytic.trajectory`: camera poses (:func:`look_at`, :func:`approach_trajectory`).
* :mod:`~byogg.sim.analytic.demo`: a random table-top scene seen from the start of a reach
  (:func:`make_demo_scene`).

CONVENTIONS (see :mod:`byogg.geometry.se3`):

* Camera frame OpenCV: x right, y down, z forward; pixel ``(u, v) = (column, row)``, the
  centre of the top-left pixel is ``(0, 0)``.
* ``T_world_cam`` maps camera points to the world; ``T_world_obj`` places a primitive.
* Depth is z-depth (along the optical axis), metres, ``0`` where no surface was hit.
* ``seg`` holds the index of the primitive in ``scene.primitives``, ``-1`` for no hit.
* Units: metres, radians.

Example:
    >>> import numpy as np
    >>> from byogg.geometry.camera import Intrinsics
    >>> rng = np.random.default_rng(0)
    >>> demo = make_demo_scene(rng)
    >>> K = Intrinsics(fx=300.0, fy=300.0, cx=159.5, cy=119.5, width_px=320, height_px=240)
    >>> rgb, depth, seg = render(demo.scene, K, np.eye(4))
    >>> rgb.shape, depth.dtype, int(seg[120, 160]) == demo.target.index
    ((240, 320, 3), dtype('float32'), True)
"""

from byogg.sim.analytic.demo import DemoScene, TargetInfo, make_demo_scene
from byogg.sim.analytic.primitives import Box, Cylinder, Plane, Primitive, Scene, Sphere
from byogg.sim.analytic.raycast import cast_ray, render, render_sequence
from byogg.sim.analytic.texture import Texture
from byogg.sim.analytic.trajectory import approach_trajectory, look_at

__all__ = [
    "Texture",
    "Plane",
    "Sphere",
    "Box",
    "Cylinder",
    "Primitive",
    "Scene",
    "TargetInfo",
    "DemoScene",
    "render",
    "render_sequence",
    "look_at",
    "approach_trajectory",
    "make_demo_scene",
    "cast_ray",
]
