"""Training images for the ``tiny`` depth network that look more like a real camera's, at real-world scales.

Two steps, each resumable (existing files are kept):

1. ``OUT/clean``: a MuJoCo depth data set (:func:`byogg.sim.depth_dataset.generate_depth_dataset`) with the
   view and table statistics of real tabletop recordings rather than the palm camera's: camera 0.3-1.2 m from
   its look-at point (``--distance``), 10-87 deg down (oblique hand-held views to overhead views,
   ``--elevation``), roll up to 45 deg, table tops 0.6-0.95 m above the floor and up to 1.8 x 1.2 m; the light
   and material randomisation of :mod:`byogg.sim.scene_randomise` on every view (the generator's own).
   With ``--surfaces mixed`` (or ``plain``, ``glossy``, ``repetitive``) the table and the objects are also
   restyled by :class:`byogg.sim.surfaces.Surfacer` (plain one-colour, glossy and repetitive surfaces beside
   the procedural textures: real tables are often plain, which the textured renders never are), through the
   generator's ``surfaces`` option (:class:`byogg.sim.depth_dataset.DepthDatasetConfig`).
2. ``OUT/fx``: the same images through a real camera (:class:`byogg.sim.camera_effects.CameraSimulator`, one
   camera drawn per image from the ``--effects`` preset): vignetting, shot and read noise, auto-exposure
   (the frame-0 gain error), grey-world white balance (its frame-0 error), the camera's gamma and JPEG.
   The frames are still (no motion blur: exposure and readout set to 0); ``depth/`` is the clean render's
   (hard links), ``intrinsics.txt`` the same.

Both folders have the depth-dataset layout that ``byogg train depth`` and ``byogg eval depth`` read::

    python scripts/depth_real_data.py /tmp/depth29/data/real_hannes --n 2000 --seed 71
    python scripts/depth_real_data.py /tmp/depth29/data/real_f460 --n 1500 --seed 72 --camera configs/cameras/f460.txt

Image ``i`` of ``fx`` uses the seed ``(seed, 1000003, i)`` for its camera and noise, so the output does not
depend on the order or the number of workers.
"""

from __future__ import annotations

import argparse
import os
import shutil
from dataclasses import replace
from pathlib import Path

import numpy as np

from byogg.io.images import read_rgb, write_rgb
from byogg.io.sequence import open_depth_dataset
from byogg.sim.camera_effects import CameraSimulator, camera_effects_preset
from byogg.sim.depth_dataset import DepthDatasetConfig, generate_depth_dataset
from byogg.sim.scene import SceneConfig
from byogg.sim.surfaces import surface_preset

FX_SEED_KEY = 1000003


def real_scale_config(camera: str, distance_m: tuple[float, float], elevation_deg: tuple[float, float]
                      ) -> DepthDatasetConfig:
    """The depth-dataset config of real tabletop views (module docstring)."""
    scene = SceneConfig(n_objects_min=1, n_objects_max=10, table_size_x_m=(1.0, 1.8), table_size_y_m=(0.7, 1.2),
                        table_height_m=(0.6, 0.95))
    return DepthDatasetConfig(camera=camera, split="known+procedural", scene=scene, distance_m=distance_m,
                              elevation_deg=elevation_deg, axis_jitter_deg=15.0, roll_deg=45.0,
                              p_look_at_object=0.8, min_valid_fraction=0.5)


def apply_camera_effects(src: Path, dst: Path, preset: str, seed: int) -> int:
    """Write ``dst``: every image of ``src`` through one still camera drawn from ``preset``; returns images made."""
    seq = open_depth_dataset(src)
    effects = camera_effects_preset(preset)
    if effects is None:
        raise SystemExit("--effects off: nothing to apply")
    (dst / "rgb").mkdir(parents=True, exist_ok=True)
    (dst / "depth").mkdir(parents=True, exist_ok=True)
    shutil.copyfile(src / "intrinsics.txt", dst / "intrinsics.txt")
    K = seq.intrinsics
    T = np.eye(4)[None]
    made = 0
    for rgb_path, depth_path in zip(seq.rgb_paths, seq.depth_paths, strict=True):
        out_rgb = dst / "rgb" / f"{rgb_path.stem}.png"
        out_depth = dst / "depth" / depth_path.name
        if not out_depth.exists():
            os.link(depth_path, out_depth)
        if out_rgb.exists():
            continue
        i = int(rgb_path.stem)
        rng = np.random.default_rng(np.random.SeedSequence([seed, FX_SEED_KEY, i]))
        params = replace(effects.draw(rng), exposure_s=0.0, readout_s=0.0)
        cam = CameraSimulator(params, K, T, 30.0, seed=(seed, FX_SEED_KEY, i))
        rgb = read_rgb(rgb_path)
        tmp = dst / "rgb" / f".{rgb_path.stem}.tmp.png"
        write_rgb(tmp, cam.frame(0, _no_render, sharp_rgb=rgb))
        os.replace(tmp, out_rgb)
        made += 1
    return made


def _no_render(T_world_cam: np.ndarray) -> np.ndarray:
    raise RuntimeError("still frames: the sharp render is always given")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("out", type=Path)
    ap.add_argument("--n", type=int, required=True)
    ap.add_argument("--seed", type=int, required=True)
    ap.add_argument("--camera", default="hannes", help="hannes | d435 | an intrinsics file")
    ap.add_argument("--distance", type=float, nargs=2, default=(0.3, 1.2), metavar=("MIN", "MAX"))
    ap.add_argument("--elevation", type=float, nargs=2, default=(10.0, 87.0), metavar=("MIN", "MAX"))
    ap.add_argument("--effects", default="default", help="camera-effects preset: default | strong")
    ap.add_argument("--surfaces", default="textured", help="textured (the scene's own) | mixed | plain | glossy | repetitive")
    ap.add_argument("--workers", type=int, default=2)
    args = ap.parse_args()
    cfg = real_scale_config(args.camera, tuple(args.distance), tuple(args.elevation))
    if args.surfaces != "textured":
        cfg = replace(cfg, surfaces=surface_preset(args.surfaces))
    generate_depth_dataset(args.n, args.seed, args.out / "clean", cfg, workers=args.workers, progress=False)
    made = apply_camera_effects(args.out / "clean", args.out / "fx", args.effects, args.seed)
    print(f"{args.out}: {args.n} images; camera effects applied to {made} new")


if __name__ == "__main__":
    main()
