"""``byogg demo``: synthesise one approach sequence (or reuse the cached one) and run the pipeline on it."""

from __future__ import annotations

import json
import os
import time
from pathlib import Path

import click

from byogg import __version__
from byogg.cli.run_cmd import build_run_config, frame_progress, stage_options
from byogg.errors import require_package
from byogg.eval.pipeline import evaluate_run
from byogg.io.outputs import check_out_dir
from byogg.run.outputs import summary_lines
from byogg.run.replay import run_to_dir
from byogg.sim.approach import PLANNER_VERSION
from byogg.sim.sequences import SequenceConfig, generate_sequence


def _cache_root() -> Path:
    base = os.environ.get("BYOGG_CACHE") or os.path.join(os.environ.get("XDG_CACHE_HOME", str(Path.home() / ".cache")), "byogg")
    return Path(base)


@click.command("demo")
@click.option("--out", default=Path("byogg-demo"), show_default=True, type=click.Path(path_type=Path),
              help="Output directory of the run (summary.png, result.json, ...).")
@click.option("--scene-seed", default=0, show_default=True, type=int, help="Seed of the synthetic scene and approach.")
@click.option("--sequence", "sequence_dir", default=None, type=click.Path(path_type=Path),
              help="Where to keep the synthetic sequence (default: a cache folder, reused when present).")
@click.option("--fresh", is_flag=True, help="Render the sequence again even if a cached one exists.")
@stage_options
def demo_cmd(out: Path, scene_seed: int, sequence_dir: Path | None, fresh: bool, depth: str | None, grasps: str | None,
             odometry: str | None, config_path: Path | None, seed: int | None, overrides: tuple[str, ...]) -> None:
    """Render an eye-in-hand approach to one of the paper's objects in a procedural tabletop scene
    (MuJoCo, offscreen), run the whole pipeline with the embedded defaults and write OUT/summary.png."""
    check_out_dir(out)
    os.environ.setdefault("MUJOCO_GL", "egl")  # offscreen rendering without a display (set before mujoco loads)
    require_package("mujoco", "sim")
    cfg = build_run_config(config_path, depth, grasps, odometry, seed, overrides=overrides)
    seq = sequence_dir or _cache_root() / "demo" / f"seq-seed{scene_seed}-v{__version__}-planner{PLANNER_VERSION}"
    t0 = time.perf_counter()
    if fresh or not (seq / "meta.json").is_file():
        click.echo(f"rendering a synthetic approach sequence (seed {scene_seed}) into {seq} ...")
        generate_sequence(SequenceConfig(), scene_seed, seq)
        click.echo(f"  rendered in {time.perf_counter() - t0:.1f} s")
    else:
        click.echo(f"reusing the synthetic sequence in {seq} (--fresh renders it again)")
    objects = json.loads((seq / "truth" / "objects.json").read_text())
    names = [o["name"] for o in objects["objects"]]
    target = next(o["name"] for o in objects["objects"] if o["id"] == objects["target_id"])
    click.echo(f"scene: {len(names)} objects on the table ({', '.join(names)}); the user reaches for the {target}")

    t1 = time.perf_counter()
    with frame_progress() as progress:
        res = run_to_dir(seq, out, cfg, progress=progress)
    wall = time.perf_counter() - t1
    for line in summary_lines(res):
        click.echo(line)
    q = evaluate_run(seq, out)
    if res.selected is not None:
        click.echo(f"against ground truth: trajectory ATE {1e3 * q.ate_m:.2f} mm; selected contact "
                   f"{1e3 * q.contact_to_target_m:.1f} mm from the {target}'s surface; "
                   f"{q.grasps_on_target}/{q.n_grasps} candidates on the {target}")
    click.echo(f"pipeline wall time {wall:.1f} s for {len(res.poses)} frames")
    click.echo(f"summary picture: {out / 'summary.png'}")
