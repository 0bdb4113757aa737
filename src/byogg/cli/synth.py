"""``byogg synth``: synthetic approach sequences and the SynV2 depth dataset (needs the ``sim`` extra).

Examples::

    byogg synth sequences --n 20 --seed 0 --out data/synth_seqs --camera hannes
    byogg synth sequences --n 5 --seed 1 --out data/mugs --objects mug,baseball --camera d435
    byogg synth depth-dataset --n 2000 --seed 0 --out data/synv2_known --split-objects known
    byogg synth depth-dataset --n 200000 --seed 0 --out /shared/synv2 --executor ray --ray-address HEAD:6379
"""

from __future__ import annotations

from dataclasses import replace

import click

from byogg.cli.executor_opts import executor_config, executor_options
from byogg.errors import ConfigError
from byogg.sim.camera_effects import CAMERA_EFFECT_PRESETS, camera_effects_preset
from byogg.sim.depth_dataset import VIEW_PRESETS, DepthDatasetConfig, generate_depth_dataset
from byogg.sim.hand_in_view import HandInViewConfig
from byogg.sim.objects import object_names
from byogg.sim.pybullet_world import generate_sequences as generate_bullet_sequences
from byogg.sim.pybullet_world.config import bullet_config
from byogg.sim.sequences import SequenceConfig, generate_sequences
from byogg.sim.surfaces import SURFACE_PRESETS, surface_preset


def _names(value: tuple[str, ...]) -> tuple[str, ...]:
    out: list[str] = []
    for v in value:
        out += [x.strip() for x in v.split(",") if x.strip()]
    return tuple(out)


@click.group("synth")
def synth() -> None:
    """Synthetic data from procedural MuJoCo tabletops (deterministic for a seed, parallel, resumable)."""


@synth.command("sequences")
@click.option("--n", "n", type=click.IntRange(min=0), required=True, help="Number of sequences.")
@click.option("--seed", type=int, default=0, show_default=True, help="Base seed (sequence i uses (seed, i)).")
@click.option("--out", "out", type=click.Path(file_okay=False), required=True, help="Output directory.")
@click.option("--objects", multiple=True, help="Target objects (comma-separated catalogue names; default: the "
              "paper's five). 'known'/'unknown'/'all' pick a split.")
@click.option("--distractors", type=click.Choice(["all", "known", "unknown", "paper"]), default="all",
              show_default=True, help="Catalogue split the other objects come from.")
@click.option("--max-objects", type=click.IntRange(1, 30), default=6, show_default=True,
              help="Most objects on the table (target included).")
@click.option("--camera", default="hannes", show_default=True, help="hannes | d435 | an intrinsics file.")
@click.option("--size", nargs=2, type=int, default=None, help="Image width and height (scales the camera).")
@click.option("--image-format", type=click.Choice(["png", "jpg"]), default="png", show_default=True)
@click.option("--camera-effects", type=click.Choice(["off", *CAMERA_EFFECT_PRESETS]), default="off", show_default=True,
              help="A real camera on rgb/ (blur, rolling shutter, noise, exposure, white balance, vignetting, JPEG), "
                   "drawn per sequence; depth/ and truth/ stay clean (docs/synthetic.md).")
@click.option("--surfaces", type=click.Choice(["textured", *SURFACE_PRESETS]), default="textured", show_default=True,
              help="Table and object surfaces: textured, or plain / glossy / repetitive, or a mix drawn per sequence.")
@click.option("--hand-in-view", is_flag=True, help="Fingers and a palm edge of the hand at an image border.")
@click.option("--renderer", type=click.Choice(["mujoco", "pybullet"]), default="mujoco", show_default=True,
              help="mujoco: the world the components are developed in; pybullet: a second world for "
                   "evaluation (another renderer, other meshes and textures; the render2 extra; at most 4 "
                   "objects, --objects from its catalogue or named/blobs/all; --camera-effects apply, --distractors "
                   "does not).")
@click.option("--workers", type=click.IntRange(min=1), default=2, show_default=True, help="Processes.")
@executor_options
@click.option("--no-progress", is_flag=True, help="Hide the progress bar.")
def sequences_cmd(n: int, seed: int, out: str, objects: tuple[str, ...], distractors: str, max_objects: int,
                  camera: str, size: tuple[int, int] | None, image_format: str, camera_effects: str, surfaces: str,
                  hand_in_view: bool, renderer: str,
                  workers: int, executor: str, ray_address: str | None, ray_data: str, no_progress: bool) -> None:
    """Eye-in-hand approach sequences (rgb, depth, poses, truth/) in the sequence contract."""
    ex = executor_config(executor, ray_address, ray_data, workers=workers)
    if renderer == "pybullet":
        if surfaces != "textured" or hand_in_view:
            raise ConfigError("--surfaces, --hand-in-view: options of the MuJoCo world (--renderer mujoco)")
        w, h = size if size else (None, None)
        bcfg = bullet_config(camera=camera, width_px=w, height_px=h, objects=_names(objects),
                             max_objects=max_objects, image_format=image_format,
                             camera_effects=camera_effects_preset(camera_effects))
        paths = generate_bullet_sequences(n, seed, out, bcfg, workers=workers, progress=not no_progress, executor=ex)
        click.echo(f"{len(paths)} sequences in {out} (pybullet)")
        return
    names = _names(objects)
    if len(names) == 1 and names[0] in ("known", "unknown", "all", "paper"):
        names = object_names(names[0])
    base = SequenceConfig()
    scene = replace(base.scene, targets=names or base.scene.targets, split=distractors,
                    n_objects_max=max_objects, n_objects_min=min(base.scene.n_objects_min, max_objects))
    w, h = size if size else (None, None)
    cfg = replace(base, camera=camera, width_px=w, height_px=h, scene=scene, image_format=image_format,
                  camera_effects=camera_effects_preset(camera_effects), surfaces=surface_preset(surfaces),
                  hand=HandInViewConfig() if hand_in_view else None)
    cfg.intrinsics()  # fail early on a bad camera
    paths = generate_sequences(n, seed, out, cfg, workers=workers, progress=not no_progress, executor=ex)
    click.echo(f"{len(paths)} sequences in {out}")


@synth.command("depth-dataset")
@click.option("--n", "n", type=click.IntRange(min=0), required=True, help="Number of RGB + depth pairs.")
@click.option("--seed", type=int, default=0, show_default=True, help="Base seed (scene s uses (seed, s)).")
@click.option("--out", "out", type=click.Path(file_okay=False), required=True, help="Output directory.")
@click.option("--split-objects", "split", type=click.Choice(["known", "unknown", "all", "known+procedural"]),
              default="known", show_default=True,
              help="Objects in the scenes: known (training), unknown (test), all, or known+procedural (the known "
                   "objects and 64 random boxes, cans, bottles and balls, for training).")
@click.option("--camera", default="hannes", show_default=True, help="hannes | d435 | an intrinsics file.")
@click.option("--size", nargs=2, type=int, default=None, help="Image width and height (scales the camera).")
@click.option("--views", type=click.Choice(["synv2", "handcam"]), default="synv2", show_default=True,
              help="Camera views: any view of the table (synv2) or the palm camera at the start of a reach (handcam).")
@click.option("--views-per-scene", type=click.IntRange(min=1), default=4, show_default=True)
@click.option("--max-objects", type=click.IntRange(1, 30), default=10, show_default=True)
@click.option("--image-format", type=click.Choice(["png", "jpg"]), default="png", show_default=True)
@click.option("--workers", type=click.IntRange(min=1), default=2, show_default=True, help="Processes.")
@executor_options
@click.option("--no-progress", is_flag=True, help="Hide the progress bar.")
def depth_dataset_cmd(n: int, seed: int, out: str, split: str, camera: str, size: tuple[int, int] | None, views: str,
                      views_per_scene: int, max_objects: int, image_format: str, workers: int, executor: str,
                      ray_address: str | None, ray_data: str, no_progress: bool) -> None:
    """SynV2-style RGB + metric depth pairs (random clutter, camera axis, lights, materials)."""
    ex = executor_config(executor, ray_address, ray_data, workers=workers)
    base = DepthDatasetConfig(**VIEW_PRESETS[views])
    w, h = size if size else (None, None)
    cfg = replace(base, camera=camera, width_px=w, height_px=h, split=split, views_per_scene=views_per_scene,
                  image_format=image_format,
                  scene=replace(base.scene, n_objects_max=max_objects, n_objects_min=min(base.scene.n_objects_min,
                                                                                          max_objects)))
    cfg.intrinsics()
    generate_depth_dataset(n, seed, out, cfg, workers=workers, progress=not no_progress, executor=ex)
    click.echo(f"{n} images in {out} (objects: {split})")
