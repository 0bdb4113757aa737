"""``byogg sim ...``: closed-loop simulated user trials (needs the ``sim`` extra).

Examples::

    byogg sim trials --method byogg --depth sensor --subjects 5 --trials-per-object 6 --seed 0 --out runs/byogg
    byogg sim trials --method cc-ssc --subjects 5 --trials-per-object 6 --seed 0 --out runs/cc_ssc --workers 2
    byogg sim trials --method byogg --subjects 2 --trials-per-object 1 --set trial.retry.byogg=rewrap --out runs/rw
    byogg sim trials --config runs/byogg/config.toml --out runs/byogg_again
    byogg sim trials --config runs/byogg/config.toml --out /shared/runs/byogg --executor ray --ray-address HEAD:6379
"""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Any

import click

from byogg.cli.executor_opts import executor_config, executor_options
from byogg.eval.trials import read_trials, summary_table
from byogg.io.outputs import check_out_dir
from byogg.io.toml import apply_overrides, read_toml
from byogg.sim.trials import METHODS, PipelineSettings, run_study, study_config_from_table
from byogg.sim.trials.components import build_pipeline

__all__ = ["sim_group", "study_table_from_options"]


@click.group("sim")
def sim_group() -> None:
    """Closed-loop simulations with the Hannes hand in MuJoCo."""


def _names(values: tuple[str, ...]) -> list[str]:
    return [x.strip() for v in values for x in v.split(",") if x.strip()]


def study_table_from_options(
    config_path: Path | None,
    flags: dict[str, Any],
    components: dict[str, str | None],
    overrides: tuple[str, ...],
) -> dict[str, Any]:
    """The study's TOML table: the ``--config`` file, then the flags, then each ``--set``.

    ``flags`` are ``[study]`` keys (None: not given). A component name (``--depth``, ...) other than the file's
    drops the file's parameters of that component; the same name keeps them.

    Raises:
        ConfigError: a missing or invalid file, or a malformed ``--set``.
    """
    table = read_toml(config_path) if config_path is not None else {}
    study = table.setdefault("study", {})
    if not isinstance(study, dict):
        study = table["study"] = {}  # not a table: the study config rejects it below
    study.update({k: v for k, v in flags.items() if v is not None})
    pipeline = table.setdefault("pipeline", {})
    for stage, name in components.items():
        if name is None or not isinstance(pipeline, dict):
            continue
        spec = pipeline.setdefault(stage, {})
        current = (
            spec.get("name", getattr(PipelineSettings(), stage).name) if isinstance(spec, dict) else None
        )
        pipeline[stage] = {**spec, "name": name} if current == name else {"name": name}
    return apply_overrides(table, overrides)


_SET_HELP = (
    "Set any key of the study config (dotted KEY=VALUE, VALUE in TOML; repeatable; after --config and the "
    "flags), e.g. trial.retry.byogg=rewrap."
)


@sim_group.command("trials")
@click.option(
    "--config",
    "config_path",
    default=None,
    type=click.Path(dir_okay=False, path_type=Path),
    help="Study TOML file: [study], [pipeline] (byogg's components, name + params) and [trial.*] tables; any key "
    "left out has its default. An OUT/config.toml reproduces that study.",
)
@click.option("--set", "overrides", multiple=True, metavar="KEY=VALUE", help=_SET_HELP)
@click.option(
    "--method",
    type=click.Choice(list(METHODS)),
    default=None,
    help="byogg (shared autonomy) or an EMG sequential-switching baseline (study.method).",
)
@click.option(
    "--subjects", type=click.IntRange(min=1), default=None, help="Simulated subjects (study.subjects)."
)
@click.option(
    "--trials-per-object",
    type=click.IntRange(min=1),
    default=None,
    help="Trials of each object per subject (study.trials_per_object).",
)
@click.option(
    "--objects",
    multiple=True,
    help="Target objects, comma-separated (study.objects; default: the paper's five).",
)
@click.option("--seed", type=click.IntRange(min=0), default=None, help="Study seed (study.seed; default 0).")
@click.option(
    "--depth",
    default=None,
    help="byogg: depth estimator (pipeline.depth.name; `byogg list`); default sensor.",
)
@click.option(
    "--grasps", default=None, help="byogg: grasp generator (pipeline.grasps.name); default antipodal."
)
@click.option("--odometry", default=None, help="byogg: odometry (pipeline.odometry.name); default anchored.")
@click.option(
    "--out", "out", type=click.Path(file_okay=False, path_type=Path), required=True, help="Output folder."
)
@click.option(
    "--workers",
    type=click.IntRange(min=1),
    default=None,
    help="Processes (study.workers; default 2; with --executor ray and no --ray-address, the CPUs of the local "
    "cluster); the rows do not depend on it.",
)
@click.option(
    "--video", "videos", multiple=True, type=int, help="Trial number to record (mp4 + PNG strip); repeatable."
)
@executor_options
@click.option("--no-progress", is_flag=True, help="Hide the progress bar.")
def trials_cmd(
    config_path: Path | None,
    overrides: tuple[str, ...],
    method: str | None,
    subjects: int | None,
    trials_per_object: int | None,
    objects: tuple[str, ...],
    seed: int | None,
    depth: str | None,
    grasps: str | None,
    odometry: str | None,
    out: Path,
    workers: int | None,
    videos: tuple[int, ...],
    executor: str,
    ray_address: str | None,
    ray_data: str,
    no_progress: bool,
) -> None:
    """Run simulated user trials. OUT gets trials.csv (a row per trial: trial, subject, object, method,
    outcome, total_time_s, start_s, stop_s, then the components, failure reasons and what the trial did),
    config.toml (the whole resolved study: --config OUT/config.toml reproduces its rows) and parts/ (a file
    per trial: a stopped study resumes).

    --method, --subjects and --trials-per-object are needed unless the --config file sets them. The
    experiment switches are keys of the study config (docs/trials.md), set with --set, e.g.:

    \b
      study.clutter=3                       objects on the table, target included
      trial.retry.max_attempts=1            attempts per trial (1..5; default 2)
      trial.retry.byogg=rewrap              byogg's further attempt: retrigger (default) | rewrap
      trial.retry.ssc=rewrap                SSC's further attempt: rereach (default) | rewrap
      pipeline.grasp_attempts=1             clouds sampled from D0 at the trigger (default 3)
      pipeline.search_every_frames=0        later approach frames tried as the reference (default 10; 0: off)
      pipeline.prefer_executable=false      prefer grasps the hand executes as planned (default true)
      pipeline.grasps_see_the_hand=true     antipodal keeps the simulated hand off the table (default false)
      pipeline.hand.params.wrist_plan=forearm_swing   the Hannes wrist plan (default camera)
      pipeline.depth.params.weights=PATH    e.g. your own tiny weights
      trial.right_hand_fold_wps=false       the authors' right-hand rule (default true)
      trial.byogg.user_corrects_depth=false the user wraps onto the grasp where D0 put it
    """
    check_out_dir(out)
    flags = {
        "method": method,
        "subjects": subjects,
        "trials_per_object": trials_per_object,
        "objects": _names(objects) or None,
        "seed": seed,
        "workers": workers,
    }
    table = study_table_from_options(
        config_path, flags, {"depth": depth, "grasps": grasps, "odometry": odometry}, overrides
    )
    study = table["study"] if isinstance(table.get("study"), dict) else {}
    for key, flag in (
        ("method", "--method"),
        ("subjects", "--subjects"),
        ("trials_per_object", "--trials-per-object"),
    ):
        if key not in study:
            raise click.UsageError(f"Missing option '{flag}' (or study.{key} in --config or --set).")
    cfg = study_config_from_table(table)
    ex = executor_config(executor, ray_address, ray_data, workers=cfg.study.workers)
    if cfg.study.method == "byogg":
        build_pipeline(cfg)  # unknown names, bad parameters or weights fail here, before any trial
    path, _ = run_study(
        cfg, out, progress=not no_progress and sys.stderr.isatty(), video_trials=tuple(videos), executor=ex
    )
    for r in summary_table(read_trials(path)):
        click.echo(
            f"{r['method']}: {r['n_success']}/{r['n_trials']} successes, GSR {r['gsr_overall']:.2f}, "
            f"AGT {r['agt_mean_s']:.2f} +- {r['agt_std_s']:.2f} s"
        )
    click.echo(f"trials: {path}")
