"""``byogg depth RGB_DIR``: metric depth for a folder of images, one uint16 millimetre PNG each."""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Any

import click

__all__ = ["depth_cmd", "make_estimator", "list_images"]

_WEIGHT_FIELDS = ("weights", "weights_path", "checkpoint", "checkpoint_path")


def make_estimator(name: str, weights: Path | None) -> Any:
    """Create depth component ``name``, passing ``weights`` to its weights field (``weights``, ``checkpoint``...).

    Raises:
        UnknownComponentError: unknown name. ConfigError: ``--weights`` for a component without weights.
    """
    from byogg.depth import DEPTH
    from byogg.errors import ConfigError

    params: dict[str, Any] = {}
    if weights is not None:
        cls = DEPTH.get_config_cls(name)
        fields = {f.name for f in dataclasses.fields(cls)} if cls is not None else set()
        field = next((f for f in _WEIGHT_FIELDS if f in fields), None)
        if field is None:
            raise ConfigError(f"depth component {name!r} takes no weights file (--weights)")
        params[field] = str(weights)
    return DEPTH.create(name, **params)


def list_images(folder: Path) -> list[Path]:
    """Image files of ``folder`` sorted by name.

    Raises:
        InputError: not a folder, or no images in it.
    """
    from byogg.errors import InputError
    from byogg.io.images import IMAGE_SUFFIXES

    if not folder.is_dir():
        raise InputError(f"{folder}: not a folder of images")
    files = sorted(p for p in folder.iterdir() if p.is_file() and p.suffix.lower() in IMAGE_SUFFIXES)
    if not files:
        raise InputError(f"{folder}: no images ({', '.join(IMAGE_SUFFIXES)})")
    stems = [p.stem for p in files]
    if len(set(stems)) != len(stems):
        dup = next(s for s in stems if stems.count(s) > 1)
        raise InputError(f"{folder}: two images share the name {dup!r} (outputs are <name>.png)")
    return files


@click.command("depth")
@click.argument("rgb_dir", type=click.Path(path_type=Path))
@click.option(
    "--model", "model", default="tiny", show_default=True, help="Depth estimator (see `byogg list depth`)."
)
@click.option(
    "--weights",
    default=None,
    type=click.Path(path_type=Path),
    help="Weights file of the model (default: its own).",
)
@click.option(
    "--intrinsics",
    "intrinsics_path",
    required=True,
    type=click.Path(path_type=Path),
    help="Camera file: 'fx fy cx cy' [+ 'width height'].",
)
@click.option(
    "--out",
    required=True,
    type=click.Path(path_type=Path),
    help="Folder for <name>.png (uint16 mm, 0 = invalid).",
)
@click.option("--no-progress", is_flag=True, help="Hide the progress bar.")
def depth_cmd(
    rgb_dir: Path, model: str, weights: Path | None, intrinsics_path: Path, out: Path, no_progress: bool
) -> None:
    """Predict metric depth for every image in RGB_DIR (all one size): OUT/<name>.png, same size, millimetres."""
    import sys

    from tqdm import tqdm

    from byogg.errors import InputError
    from byogg.io.calibration import read_intrinsics
    from byogg.io.images import read_rgb, write_depth_png
    from byogg.io.outputs import AtomicDir
    from byogg.types import RgbFrame

    files = list_images(rgb_dir)
    first = read_rgb(files[0])
    K = read_intrinsics(intrinsics_path, size_wh=(first.shape[1], first.shape[0]))
    est = make_estimator(model, weights)
    with AtomicDir(out) as tmp:
        for i, f in enumerate(
            tqdm(files, desc="depth", unit="img", disable=no_progress or not sys.stderr.isatty())
        ):
            img = first if i == 0 else read_rgb(f)
            if img.shape[:2] != (K.height_px, K.width_px):
                raise InputError(
                    f"{f}: image is {img.shape[1]}x{img.shape[0]}, expected {K.width_px}x{K.height_px} like the others"
                )
            d = est.predict(RgbFrame(image_rgb_u8=img, intrinsics=K, timestamp_s=0.0, index=i))
            write_depth_png(tmp / f"{f.stem}.png", d.depth_m)
    click.echo(f"{len(files)} depth maps ({model}) in {out}/")
