"""Synthetic worlds: procedural MuJoCo tabletops, eye-in-hand approach sequences, the SynV2 depth dataset.

Modules (MuJoCo comes with the ``sim`` extra; nothing heavy is imported here):

* :mod:`byogg.sim.objects`: procedural YCB-like meshes with real dimensions, the catalogue and its
  known / unknown split (the paper's known: mustard bottle, baseball, mug; unknown: small box, spray bottle).
* :mod:`byogg.sim.textures`: procedural textures (noise, wood, marble, tiles, fabric, labels).
* :mod:`byogg.sim.mjspec`: small helpers for building MuJoCo models (quaternions, textures, materials).
* :mod:`byogg.sim.scene`: the MJCF builder (room, table, lights, settled objects) and SynV2 randomisation.
* :mod:`byogg.sim.render`: offscreen rendering with exact intrinsics: RGB, z-depth (metres), object ids.
* :mod:`byogg.sim.profiles`: the minimum-jerk profile and poses along a straight move.
* :mod:`byogg.sim.approach`: the simulated user's reach (minimum jerk, wrist roll, drift, tremor) and its planner.
* :mod:`byogg.sim.sequences`: approach sequences in the sequence contract + ground truth in ``truth/``.
* :mod:`byogg.sim.depth_dataset`: RGB + metric depth pairs for training.
* :mod:`byogg.sim.analytic`: a small numpy ray-caster for exact RGB-D of primitives (no MuJoCo).
* :mod:`byogg.sim.hannes_mjcf`: the Hannes hand in MuJoCo (model elements and the runtime).
* :mod:`byogg.sim.judge`: the physical success judge of a trial (lift and hold).
* :mod:`byogg.sim.trial_scene`, :mod:`byogg.sim.users`, :mod:`byogg.sim.ssc`, :mod:`byogg.sim.trials`:
  the closed-loop user trials (the world with the hand, simulated users, the EMG baselines, the studies).

Rendering without a GPU uses EGL with Mesa (llvmpipe); ``MUJOCO_GL`` defaults to ``egl`` here, set
before MuJoCo is imported by any module of this package.
"""

import os

os.environ.setdefault("MUJOCO_GL", "egl")
