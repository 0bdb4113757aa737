"""``byogg convert ...``: other layouts into byogg's own (public RGB-D datasets into sequence folders).

Each subcommand reads the data where the user keeps it and writes OUT atomically; nothing of the
data is part of byogg.
"""

from __future__ import annotations

import sys
from pathlib import Path

import click
from tqdm import tqdm

from byogg.errors import ConfigError
from byogg.grasp.contact_graspnet import ContactGraspNetConfig
from byogg.grasp.contact_graspnet.weights import checkpoint_settings, convert_checkpoint
from byogg.io.datasets import TUM_CAMERAS, convert_7scenes, convert_gqcnn, convert_tum_pairs, convert_tum_rgbd
from byogg.io.outputs import check_out_dir


@click.group("convert")
def convert_group() -> None:
    """Convert other layouts into byogg's (public RGB-D datasets into sequence folders)."""


def _bar(desc: str) -> tqdm:
    return tqdm(desc=desc, unit="fr", disable=not sys.stderr.isatty(), leave=False)


def _progress(bar: tqdm):  # type: ignore[no-untyped-def]
    def progress(k: int, n: int) -> None:
        bar.total = n
        bar.update(k - bar.n)

    return progress


@convert_group.command("tum-rgbd")
@click.argument("src", type=click.Path(path_type=Path))
@click.option("--out", required=True, type=click.Path(path_type=Path), help="The sequence folder to write.")
@click.option("--camera", default="ros-default", show_default=True, type=click.Choice(["auto", *TUM_CAMERAS]),
              help="Intrinsics: the dataset's ROS default (no undistortion), or the calibrated fr1/fr2/fr3 "
              "(fr1, fr2 undistort colour and depth); auto: from the folder name.")
@click.option("--start", default=0, type=click.IntRange(min=0), help="First frame to keep.")
@click.option("--max-frames", default=0, type=click.IntRange(min=0), help="Most frames to keep (0 = all).")
def tum_rgbd_cmd(src: Path, out: Path, camera: str, start: int, max_frames: int) -> None:
    """A TUM RGB-D sequence folder (rgb.txt, depth.txt, groundtruth.txt) -> a sequence folder: colour frames
    with their nearest depth (<= 20 ms) and the ground truth interpolated at their times."""
    check_out_dir(out)
    with _bar("tum-rgbd") as bar:
        meta = convert_tum_rgbd(src, out, camera=camera, start=start, max_frames=max_frames, progress=_progress(bar))
    f = meta["frames"]
    click.echo(f"{out}: {f['written']} frames ({f['rgb']} colour, {f['associated_with_depth']} with depth, "
               f"{f['with_ground_truth']} with ground truth), camera {meta['camera']}")


@convert_group.command("7scenes")
@click.argument("src", type=click.Path(path_type=Path))
@click.option("--out", required=True, type=click.Path(path_type=Path),
              help="The sequence folder (for a sequence) or the folder of sequences (for a scene's seq-*).")
@click.option("--start", default=0, type=click.IntRange(min=0), help="First frame to keep.")
@click.option("--max-frames", default=0, type=click.IntRange(min=0), help="Most frames to keep (0 = all).")
def seven_scenes_cmd(src: Path, out: Path, start: int, max_frames: int) -> None:
    """A 7-Scenes sequence folder (frame-*.color/.depth.png/.pose.txt) or scene folder (seq-*) -> sequence folders."""
    check_out_dir(out)
    with _bar("7scenes") as bar:
        written = convert_7scenes(src, out, start=start, max_frames=max_frames, progress=_progress(bar))
    click.echo(f"written: {', '.join(str(p) for p in written)}")


@convert_group.command("tum-pairs")
@click.argument("src", type=click.Path(path_type=Path))
@click.option("--out", required=True, type=click.Path(path_type=Path), help="The folder of the case_* sequences.")
@click.option("--camera", default="file", show_default=True, type=click.Choice(["file", *TUM_CAMERAS]),
              help="Intrinsics: the folder's kinect_params.txt, or a TUM camera (fr1, fr2 undistort).")
def tum_pairs_cmd(src: Path, out: Path, camera: str) -> None:
    """TUM frame pairs in the case_*/img_prev.png, dep_prev.png, pose_prev.txt layout -> a two-frame sequence each."""
    check_out_dir(out)
    written = convert_tum_pairs(src, out, camera=camera)
    click.echo(f"written: {', '.join(str(p) for p in written)}")


@convert_group.command("gqcnn")
@click.argument("src", type=click.Path(path_type=Path))
@click.option("--out", required=True, type=click.Path(path_type=Path), help="The depth data set folder to write.")
def gqcnn_cmd(src: Path, out: Path) -> None:
    """The gqcnn example images (single_object/, clutter/ with color_i.png, depth_i.npy, segmask_i.png;
    calib/primesense.intr) -> a depth data set folder for `byogg eval depth`."""
    check_out_dir(out)
    meta = convert_gqcnn(src, out)
    click.echo(f"{out}: {meta['n_images']} images")


@convert_group.command("contact-graspnet")
@click.argument("ckpt_dir", type=click.Path(path_type=Path))
@click.option("--out", required=True, type=click.Path(path_type=Path), help="The .safetensors file to write.")
def contact_graspnet_cmd(ckpt_dir: Path, out: Path) -> None:
    """NVIDIA's Contact-GraspNet TF checkpoint (a folder with checkpoint, model.ckpt-*.index/.data-*, config.yaml,
    or a checkpoint prefix) -> a safetensors file for grasps.contact_graspnet (needs the convert extra)."""
    if out.suffix != ".safetensors":
        raise ConfigError(f"--out: expected a .safetensors file name, got {out}")
    if not out.parent.is_dir():
        raise ConfigError(f"--out: folder {out.parent} does not exist")
    n, skipped, meta = convert_checkpoint(ckpt_dir, out)
    click.echo(f"{out}: {n} tensors of {meta['source']} ({skipped} optimiser/step variables skipped)")
    stated = checkpoint_settings(meta.get("config_yaml", ""))
    default = ContactGraspNetConfig()
    differ = {k: v for k, v in stated.items() if v != getattr(default, k)}
    if differ:
        lines = ", ".join(f"{k} = {v!r}" for k, v in differ.items())
        click.echo(f"the checkpoint's config.yaml differs from byogg's defaults: {lines} (set them under [grasps.params] to use them)")
