"""SynV2 scene randomisation: new lights and jittered materials on a built scene, in place (the depth dataset)."""

from __future__ import annotations

import numpy as np

from byogg.sim.mjspec import load_mujoco
from byogg.sim.scene import Scene, light_params

__all__ = ["randomise_lights", "randomise_materials"]


def randomise_lights(scene: Scene, rng: np.random.Generator) -> None:
    """SynV2: new light directions, positions and intensities (same number of lights), in place."""
    mj = load_mujoco()
    m = scene.model
    centre = np.array([0.0, scene.target.T_mj_obj[1, 3], scene.table_top_z_m])
    params = light_params(rng, centre, m.nlight)
    for i, L in enumerate(params):
        m.light_pos[i] = L["pos"]
        m.light_dir[i] = L["dir"]
        m.light_diffuse[i] = L["diffuse"]
        m.light_specular[i] = L["specular"]
        m.light_cutoff[i] = L["cutoff_deg"]
        m.light_exponent[i] = L["exponent"]
    amb = rng.uniform(0.2, 0.4)
    m.vis.headlight.ambient[:] = amb
    m.vis.headlight.diffuse[:] = 0.0
    mj.mj_forward(m, scene.data)


def randomise_materials(scene: Scene, rng: np.random.Generator, *, tint: float = 0.15) -> None:
    """SynV2: jitter every material's colour tint, specular and shininess, in place."""
    m = scene.model
    n = m.nmat
    m.mat_rgba[:, :3] = np.clip(1.0 + rng.uniform(-tint, tint, (n, 3)), 0.0, 1.0) * rng.uniform(0.85, 1.0, (n, 1))
    m.mat_specular[:] = np.clip(m.mat_specular + rng.uniform(-0.15, 0.15, n), 0.0, 1.0)
    m.mat_shininess[:] = np.clip(m.mat_shininess + rng.uniform(-0.15, 0.15, n), 0.0, 1.0)
