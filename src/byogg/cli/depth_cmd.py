"""``byogg depth RGB_DIR``: metric depth for a folder of images, one uint16 millimetre PNG each."""

from __future__ import annotations

import dataclasses
import sys
from pathlib import Path
from typing import Any

import click
from tqdm import tqdm

from byogg.depth import DEPTH
from byogg.errors import ConfigError, InputError
from byogg.io.images import write_depth_png
from byogg.io.outputs import AtomicDir, check_out_dir
from byogg.io.sequence import open_image_folder
from byogg.types import RgbFrame

__all__ = ["depth_cmd", "make_estimator", "model_weights_options"]


def model_weights_options(fn: Any) -> Any:
    """``--model NAME`` (default ``tiny``) and ``--weights F`` of the depth commands (``depth``, ``eval depth``)."""
    fn = click.option(
        "--weights",
        default=None,
        type=click.Path(path_type=Path),
        help="Weights file of the model (default: its own).",
    )(fn)
    return click.option(
        "--model", "model", default="tiny", show_default=True, help="Depth estimator (see `byogg list depth`)."
    )(fn)


_WEIGHT_FIELDS = ("weights", "weights_path", "checkpoint", "checkpoint_path")


def make_estimator(name: str, weights: Path | None) -> Any:
    """Create depth component ``name``, passing ``weights`` to its weights field (``weights``, ``checkpoint``...).

    Raises:
        UnknownComponentError: unknown name. ConfigError: ``--weights`` for a component without weights.
    """
    params: dict[str, Any] = {}
    if weights is not None:
        cls = DEPTH.get_config_cls(name)
        fields = {f.name for f in dataclasses.fields(cls)} if cls is not None else set()
        field = next((f for f in _WEIGHT_FIELDS if f in fields), None)
        if field is None:
            raise ConfigError(f"depth component {name!r} takes no weights file (--weights)")
        params[field] = str(weights)
    return DEPTH.create(name, **params)


def _check_unique_stems(folder: Path, files: list[Path]) -> None:
    """Raise InputError when two images of ``folder`` share a stem (their outputs would collide)."""
    stems = [p.stem for p in files]
    if len(set(stems)) != len(stems):
        dup = next(s for s in stems if stems.count(s) > 1)
        raise InputError(f"{folder}: two images share the name {dup!r} (outputs are <name>.png)")


@click.command("depth")
@click.argument("rgb_dir", type=click.Path(path_type=Path))
@model_weights_options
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
    check_out_dir(out)
    seq = open_image_folder(rgb_dir, intrinsics_path)  # one size, one camera; errors name the file
    files = seq.rgb_paths
    _check_unique_stems(rgb_dir, files)
    K = seq.intrinsics
    est = make_estimator(model, weights)
    with AtomicDir(out) as tmp:
        for i, f in enumerate(
            tqdm(files, desc="depth", unit="img", disable=no_progress or not sys.stderr.isatty())
        ):
            img, _ = seq.read(i)
            d = est.predict(RgbFrame(image_rgb_u8=img, intrinsics=K, timestamp_s=0.0, index=i))
            write_depth_png(tmp / f"{f.stem}.png", d.depth_m)
    click.echo(f"{len(files)} depth maps ({model}) in {out}/")
