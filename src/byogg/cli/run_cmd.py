"""``byogg run SEQ --out OUT``: replay a recorded sequence through the controller."""

from __future__ import annotations

import sys
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import click
from tqdm import tqdm

from byogg.errors import InputError
from byogg.io.outputs import check_out_dir
from byogg.io.toml import parse_with_overrides, read_toml
from byogg.run.config import RunConfig, override_components, run_config_from_dict
from byogg.run.outputs import summary_lines
from byogg.run.replay import run_to_dir


def stage_options(f):  # type: ignore[no-untyped-def]
    """The component and config options shared by ``run``, ``demo`` and ``eval pipeline``."""
    for opt in reversed([
        click.option("--depth", default=None, help="Depth estimator (see `byogg list depth`); default: sensor."),
        click.option("--grasps", default=None, help="Grasp generator; default: antipodal."),
        click.option("--odometry", default=None, help="Odometry; default: anchored."),
        click.option("--config", "config_path", default=None, type=click.Path(path_type=Path),
                     help="TOML run configuration ([pipeline], [pipeline.depth], ..., [controller], [trigger]; "
                     "a run's OUT/config.toml runs it again)."),
        click.option("--seed", default=None, type=int, help="Random seed (point-cloud and grasp sampling)."),
        click.option("--set", "overrides", multiple=True, metavar="KEY=VALUE",
                     help="Set any key of the configuration, e.g. --set pipeline.selection.trigger_distance_m=0.08 "
                     "(repeatable; after --config and the options above)."),
    ]):
        f = opt(f)
    return f


def build_run_config(
    config_path: Path | None,
    depth: str | None = None,
    grasps: str | None = None,
    odometry: str | None = None,
    seed: int | None = None,
    *,
    overrides: tuple[str, ...] | list[str] = (),
    trigger: str | None = None,
    trigger_frame: int | None = None,
) -> RunConfig:
    """The run configuration of the command line: the ``--config`` file (or the defaults), the options over it
    (a component name other than the file's drops the file's params), then each ``--set KEY=VALUE``.

    Raises:
        ConfigError: a missing or invalid file, an unknown or misplaced key, a bad value (naming the file).
    """
    data: dict[str, Any] = read_toml(config_path) if config_path is not None else {}
    pipeline = data.get("pipeline", {})
    if isinstance(pipeline, dict):
        pipeline = override_components(pipeline, {"depth": depth, "grasps": grasps, "odometry": odometry})
        if seed is not None:
            pipeline["seed"] = seed
        data["pipeline"] = pipeline
    if trigger is not None or trigger_frame is not None:
        table = data.setdefault("trigger", {})
        if isinstance(table, dict):
            table["source"] = trigger or "frame"
            if trigger_frame is not None:
                table["frame"] = trigger_frame
    return parse_with_overrides(data, overrides, run_config_from_dict, config_path)


@contextmanager
def frame_progress() -> Iterator[Callable[[int, int], None]]:
    """A progress bar of the frames read (on a terminal only), as ``progress(frames read, total)``."""
    with tqdm(desc="frames", unit="fr", disable=not sys.stderr.isatty(), leave=False) as bar:
        def progress(k: int, n: int) -> None:
            bar.total = n
            bar.update(k - bar.n)

        yield progress


@click.command("run")
@click.argument("seq", type=click.Path(path_type=Path))
@click.option("--out", "out", required=True, type=click.Path(path_type=Path),
              help="Output directory (written atomically, with the complete configuration as config.toml).")
@stage_options
@click.option("--trigger-frame", default=None, type=int, help="Reference frame index (start trigger); default 0.")
@click.option("--trigger", "trigger_mode", default=None, type=click.Choice(["frame", "emg"]),
              help="'emg': start from emg.csv with the configured EMG detector (default co-contraction).")
@click.option("--intrinsics", default=None, type=click.Path(path_type=Path), help="Intrinsics file (for a video SEQ).")
def run_cmd(seq: Path, out: Path, depth: str | None, grasps: str | None, odometry: str | None, config_path: Path | None,
            seed: int | None, overrides: tuple[str, ...], trigger_frame: int | None, trigger_mode: str | None,
            intrinsics: Path | None) -> None:
    """Replay SEQ (a sequence folder or a video) and write result.json, grasps.json,
    trajectory.txt, depth0.png, summary.png and config.toml to OUT."""
    check_out_dir(out)
    if trigger_mode == "emg" and trigger_frame is not None:
        raise InputError("--trigger emg and --trigger-frame are exclusive")
    cfg = build_run_config(config_path, depth, grasps, odometry, seed, overrides=overrides,
                           trigger=trigger_mode, trigger_frame=trigger_frame)
    with frame_progress() as progress:
        res = run_to_dir(seq, out, cfg, intrinsics_path=intrinsics, progress=progress)
    for line in summary_lines(res):
        click.echo(line)
    click.echo(f"outputs: {out}/ (result.json, grasps.json, trajectory.txt, depth0.png, summary.png, config.toml)")
