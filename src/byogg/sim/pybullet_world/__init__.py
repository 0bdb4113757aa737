"""A second world for evaluation: approach sequences rendered by pybullet, with other meshes and textures.

The components are developed against the MuJoCo world (:mod:`byogg.sim.sequences`). This package
makes the same sequence folders (the sequence contract, ``truth/`` included) from a world that
shares none of that world's renderer, meshes or textures, so that figures measured on it are
not measured on the world that tuned them (``byogg synth sequences --renderer pybullet``):

* renderer: pybullet's CPU TinyRenderer (no OpenGL), the camera's intrinsics mapped exactly onto
  its projection matrix (:mod:`~byogg.sim.pybullet_world.camera`), metric z-depth from its
  z-buffer, segmentation from its body ids;
* objects: meshes shipped with pybullet (a mug, a duck, a teddy, ..., and 1000 procedurally
  generated blobs; :mod:`~byogg.sim.pybullet_world.catalogue`), 1-4 on the table, settled by
  Bullet's physics;
* surfaces: plain, wood-like and repetitive procedural textures in any colour
  (:mod:`~byogg.sim.pybullet_world.textures`); lighting from pybullet's own options;
* the reach: the project's reach planner (:mod:`byogg.sim.approach`), casting its rays into the
  pybullet scene (:class:`~byogg.sim.pybullet_world.scene.BulletScene`).

Needs the ``render2`` extra (pybullet, trimesh).
"""

from byogg.sim.pybullet_world.catalogue import CATALOGUE, NAMED, load_object, object_names
from byogg.sim.pybullet_world.config import BulletSequenceConfig, WorldConfig
from byogg.sim.pybullet_world.scene import BulletScene
from byogg.sim.pybullet_world.sequences import GENERATOR, generate_sequence, generate_sequences
from byogg.sim.pybullet_world.world import build_world

__all__ = ["CATALOGUE", "NAMED", "load_object", "object_names", "BulletSequenceConfig", "WorldConfig", "BulletScene",
           "GENERATOR", "generate_sequence", "generate_sequences", "build_world"]
