"""Procedural YCB-like objects: triangle meshes with real dimensions and a catalogue.

Every object is a set of *parts*; each part is a closed triangle mesh with per-vertex
texture coordinates and a material *role* ("body", "cap", "label", ...). MuJoCo collides a
mesh geom as the convex hull of its vertices, so non-convex shapes (a mug handle, a banana,
a hammer) are split into nearly convex parts: the hulls then follow the visible surface
and objects rest on the table where they are drawn.

* :mod:`~byogg.sim.objects.mesh`: meshes and the solids they are built from (revolve, box, sweep).
* :mod:`~byogg.sim.objects.model`: parts, materials, rest poses, :class:`ObjectModel`.
* :mod:`~byogg.sim.objects.shapes`: how each object is shaped (its builder).
* :mod:`~byogg.sim.objects.catalogue`: the catalogue, its splits, the procedural objects, :func:`make_object`.

Object frame (canonical, "upright"): metres, z up, origin at the centre of the object's
axis-aligned bounding box; ``dims_m`` are the box extents along x, y, z. Elongated objects
that lie on a table (banana, tools, marker) are modelled lying, long axis along x.

Known / unknown split (as in the paper: the depth network's training data holds the
*known* objects; the *unknown* ones are never shown to it). The paper's five test objects:
known = mustard_bottle, baseball, mug; unknown = small_box (stock-cube box), spray_bottle.
The extra objects are split so that every category has members on both sides:

=========  ==============================================================  ==========================================================
category   known                                                           unknown
=========  ==============================================================  ==========================================================
bottle     mustard_bottle, water_bottle                                     spray_bottle, bleach_bottle
ball       baseball                                                         tennis_ball
mug/cup    mug, bowl                                                        glass
box        cracker_box, pudding_box, wood_block                             small_box, sugar_box, gelatin_box
can        soda_can, master_chef_can, potted_meat_can                       tomato_soup_can, chips_can
fruit      apple, lemon, banana                                             orange
tool       screwdriver                                                      hammer, marker
=========  ==============================================================  ==========================================================

Dimensions follow the YCB object set where an object has a YCB counterpart (rounded to the
millimetre); the others are typical of the real thing.
"""

from byogg.sim.objects.catalogue import (
    CATALOGUE,
    N_PROCEDURAL,
    OBJECT_SPLITS,
    PAPER_OBJECTS,
    make_object,
    object_names,
    procedural_name,
)
from byogg.sim.objects.mesh import Mesh, box_mesh, revolve, sweep
from byogg.sim.objects.model import MaterialHint, ObjectInfo, ObjectModel, Part, RestPose

__all__ = [
    "Mesh",
    "Part",
    "RestPose",
    "MaterialHint",
    "ObjectModel",
    "ObjectInfo",
    "CATALOGUE",
    "PAPER_OBJECTS",
    "N_PROCEDURAL",
    "OBJECT_SPLITS",
    "procedural_name",
    "object_names",
    "make_object",
    "revolve",
    "box_mesh",
    "sweep",
]
