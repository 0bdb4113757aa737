"""``byogg run SEQ --out OUT``: replay a recorded sequence through the controller."""

from __future__ import annotations

import dataclasses
import sys
from pathlib import Path

import click


def stage_options(f):  # type: ignore[no-untyped-def]
    """The component and config options shared by ``run``, ``demo`` and ``eval pipeline``."""
    for opt in reversed([
        click.option("--depth", default=None, help="Depth estimator (see `byogg list depth`); default: sensor."),
        click.option("--grasps", default=None, help="Grasp generator; default: antipodal."),
        click.option("--odometry", default=None, help="Odometry; default: anchored."),
        click.option("--config", "config_path", default=None, type=click.Path(path_type=Path), help="TOML run configuration."),
        click.option("--seed", default=None, type=int, help="Random seed (point-cloud and grasp sampling)."),
    ]):
        f = opt(f)
    return f


def build_run_config(config_path: Path | None, depth: str | None, grasps: str | None, odometry: str | None, seed: int | None):  # type: ignore[no-untyped-def]
    """RunConfig from a TOML file with command-line component overrides."""
    from byogg.pipeline import StageSpec
    from byogg.run.config import RunConfig, load_run_config

    cfg = load_run_config(config_path) if config_path else RunConfig()
    p = cfg.pipeline
    repl: dict = {}
    for stage, name in (("depth", depth), ("grasps", grasps), ("odometry", odometry)):
        if name is not None:
            current: StageSpec = getattr(p, stage)
            repl[stage] = StageSpec(name, current.params if current.name == name else {})
    if seed is not None:
        repl["seed"] = seed
    return dataclasses.replace(cfg, pipeline=dataclasses.replace(p, **repl))


@click.command("run")
@click.argument("seq", type=click.Path(path_type=Path))
@click.option("--out", "out", required=True, type=click.Path(path_type=Path), help="Output directory (written atomically).")
@stage_options
@click.option("--trigger-frame", default=None, type=int, help="Reference frame index (start trigger); default 0.")
@click.option("--trigger", "trigger_mode", default=None, type=click.Choice(["frame", "emg"]),
              help="'emg': start from emg.csv with the configured EMG detector (default co-contraction).")
@click.option("--intrinsics", default=None, type=click.Path(path_type=Path), help="Intrinsics file (for a video SEQ).")
def run_cmd(seq: Path, out: Path, depth: str | None, grasps: str | None, odometry: str | None, config_path: Path | None,
            seed: int | None, trigger_frame: int | None, trigger_mode: str | None, intrinsics: Path | None) -> None:
    """Replay SEQ (a sequence folder or a video) and write result.json, grasps.json,
    trajectory.txt, depth0.png and summary.png to OUT."""
    from tqdm import tqdm

    from byogg.errors import InputError
    from byogg.run.outputs import summary_lines
    from byogg.run.replay import run_to_dir

    if trigger_mode == "emg" and trigger_frame is not None:
        raise InputError("--trigger emg and --trigger-frame are exclusive")
    cfg = build_run_config(config_path, depth, grasps, odometry, seed)
    with tqdm(desc="frames", unit="fr", disable=not sys.stderr.isatty(), leave=False) as bar:
        def progress(k: int, n: int) -> None:
            bar.total = n
            bar.update(k - bar.n)

        res = run_to_dir(seq, out, cfg, trigger=trigger_mode or "frame", trigger_frame=trigger_frame or 0,
                         intrinsics_path=intrinsics, progress=progress)
    for line in summary_lines(res):
        click.echo(line)
    click.echo(f"outputs: {out}/ (result.json, grasps.json, trajectory.txt, depth0.png, summary.png)")
