"""``byogg sim ...``: closed-loop simulated user trials (needs the ``sim`` extra).

Examples::

    byogg sim trials --method byogg --depth sensor --subjects 5 --trials-per-object 6 --seed 0 --out runs/byogg
    byogg sim trials --method cc-ssc --subjects 5 --trials-per-object 6 --seed 0 --out runs/cc_ssc --workers 2
    byogg sim trials --method b-ssc --subjects 2 --trials-per-object 1 --seed 0 --out runs/b --video 1 --video 3
"""

from __future__ import annotations

import sys
from pathlib import Path

import click

from byogg.cli.synth import _names
from byogg.errors import ConfigError
from byogg.hand.hannes import WRIST_PLANS


@click.group("sim")
def sim_group() -> None:
    """Closed-loop simulations with the Hannes hand in MuJoCo."""


_TRIAL_STAGES = ("depth", "grasps", "odometry")


def _trial_components(config_path: Path | None, names: dict[str, str | None]) -> dict:
    """The byogg components of a study: the --config file's [depth]/[grasps]/[odometry] (name and params), the
    command line's names over them (a name other than the file's drops the file's params), the defaults else.

    Raises:
        ConfigError: a missing or invalid file, or a section a study does not use (naming it).
    """
    from byogg.cli.run_cmd import build_run_config
    from byogg.io.toml import read_toml

    if config_path is not None:
        other = sorted(set(read_toml(config_path)) - set(_TRIAL_STAGES))
        if other:
            raise ConfigError(
                f"{config_path}: a study uses only the [depth], [grasps] and [odometry] tables, got {other}"
            )
    pc = build_run_config(config_path, names["depth"], names["grasps"], names["odometry"], None).pipeline
    return {stage: getattr(pc, stage) for stage in _TRIAL_STAGES}


@sim_group.command("trials")
@click.option(
    "--method",
    type=click.Choice(["byogg", "cc-ssc", "b-ssc"]),
    required=True,
    help="byogg (shared autonomy) or an EMG sequential-switching baseline.",
)
@click.option("--depth", default=None, help="byogg: depth estimator (`byogg list depth`); default: sensor.")
@click.option("--grasps", default=None, help="byogg: grasp generator; default: antipodal.")
@click.option("--odometry", default=None, help="byogg: odometry; default: anchored.")
@click.option(
    "--config",
    "config_path",
    default=None,
    type=click.Path(path_type=Path),
    help="byogg: TOML file with [depth], [grasps], [odometry] tables (name, params), as for `byogg run --config`: "
    "e.g. your own tiny weights. --depth/--grasps/--odometry override the names.",
)
@click.option("--subjects", type=click.IntRange(min=1), required=True, help="Simulated subjects.")
@click.option(
    "--trials-per-object",
    type=click.IntRange(min=1),
    required=True,
    help="Trials of each object per subject.",
)
@click.option("--objects", multiple=True, help="Target objects (comma-separated; default: the paper's five).")
@click.option(
    "--clutter",
    type=click.IntRange(1, 8),
    default=1,
    show_default=True,
    help="Objects on the table, target included (1: the paper's single-object trials).",
)
@click.option(
    "--max-attempts",
    type=click.IntRange(1, 5),
    default=2,
    show_default=True,
    help="Attempts per trial (every method): after a failed attempt the user tries again, as --byogg-retry and "
    "--ssc-retry say.",
)
@click.option(
    "--byogg-retry",
    type=click.Choice(["retrigger", "rewrap"]),
    default="retrigger",
    show_default=True,
    help="byogg: a further attempt triggers the pipeline again from a new reach after any failed attempt (the "
    "controller first takes the hand home), or re-wraps the same wrist after a failed lift (the earlier model).",
)
@click.option(
    "--ssc-retry",
    type=click.Choice(["rereach", "rewrap"]),
    default="rereach",
    show_default=True,
    help="SSC: after any failed attempt the user takes the hand back for a new reach and sets the wrist again (as "
    "byogg's new trigger starts a new reach), or, after a failed lift, re-wraps it with the wrist left where it is.",
)
@click.option(
    "--grasp-attempts",
    type=click.IntRange(min=1),
    default=3,
    show_default=True,
    help="byogg: clouds sampled from D0 at the trigger until the generator finds a grasp (1: the authors' one).",
)
@click.option(
    "--search-every-frames",
    type=click.IntRange(min=0),
    default=10,
    show_default=True,
    help="byogg: when the trigger frame gives no grasp, every N-th tracked approach frame is tried as the "
    "reference until one gives grasps, which count N frames later (its compute time; 0: never, the authors' "
    "controller ends the run).",
)
@click.option(
    "--right-hand-fold/--no-right-hand-fold",
    "right_hand_fold",
    default=True,
    show_default=True,
    help="The authors' right-hand rule in the Hannes mapping (WPS = -|WPS|); off: the whole PS range.",
)
@click.option(
    "--wrist-plan",
    type=click.Choice(list(WRIST_PLANS)),
    default="camera",
    show_default=True,
    help="byogg: the Hannes wrist plan: the authors' IK for the forearm at the trigger (camera), or planned "
    "for the forearm pose at the grasp, the user swinging but not rolling the forearm (forearm_swing).",
)
@click.option(
    "--prefer-executable/--no-prefer-executable",
    "prefer_executable",
    default=True,
    show_default=True,
    help="byogg: at the trigger, prefer a grasp on the same spot that the hand executes as planned (not mirrored by the right-hand rule).",
)
@click.option(
    "--grasps-see-the-hand/--grasps-see-the-gripper",
    "grasps_see_the_hand",
    default=False,
    show_default=True,
    help="byogg with antipodal grasps: also keep the simulated hand's open envelope off the table, or only the "
    "generator's Panda box gripper (as Contact-GraspNet does).",
)
@click.option(
    "--user-corrects-depth/--user-follows-the-grasp",
    "user_corrects_depth",
    default=True,
    show_default=True,
    help="byogg: the user wraps the hand onto the selected grasp as it lies on the real object they see (its "
    "centre moved along its viewing ray to the true depth), or onto the grasp where the estimated depth put it.",
)
@click.option(
    "--seed", type=int, default=0, show_default=True, help="Study seed (scenes, subjects, reaches)."
)
@click.option(
    "--out", "out", type=click.Path(file_okay=False, path_type=Path), required=True, help="Output folder."
)
@click.option("--workers", type=click.IntRange(min=1), default=2, show_default=True, help="Processes.")
@click.option(
    "--video", "videos", multiple=True, type=int, help="Trial number to record (mp4 + PNG strip); repeatable."
)
@click.option("--no-progress", is_flag=True, help="Hide the progress bar.")
def trials_cmd(
    method: str,
    depth: str | None,
    grasps: str | None,
    odometry: str | None,
    config_path: Path | None,
    subjects: int,
    trials_per_object: int,
    objects: tuple[str, ...],
    clutter: int,
    max_attempts: int,
    byogg_retry: str,
    ssc_retry: str,
    grasp_attempts: int,
    search_every_frames: int,
    right_hand_fold: bool,
    wrist_plan: str,
    prefer_executable: bool,
    grasps_see_the_hand: bool,
    user_corrects_depth: bool,
    seed: int,
    out: Path,
    workers: int,
    videos: tuple[int, ...],
    no_progress: bool,
) -> None:
    """Run simulated user trials and write OUT/trials.csv (trial,subject,object,method,outcome,total_time_s,
    start_s,stop_s, then components and failure reasons), OUT/config.json and OUT/parts/ (per trial)."""
    from byogg.eval.trials import read_trials, summary_table
    from byogg.sim.objects import PAPER_OBJECTS
    from byogg.sim.trials import TrialConfig, run_trials

    names = _names(objects) or PAPER_OBJECTS
    stages = _trial_components(config_path, {"depth": depth, "grasps": grasps, "odometry": odometry})
    cfg = TrialConfig(
        method=method,
        objects=names,
        n_objects=clutter,
        depth=stages["depth"].name,
        grasps=stages["grasps"].name,
        odometry=stages["odometry"].name,
        depth_params=dict(stages["depth"].params),
        grasps_params=dict(stages["grasps"].params),
        odometry_params=dict(stages["odometry"].params),
        max_attempts=max_attempts,
        byogg_retry=byogg_retry,
        ssc_retry=ssc_retry,
        grasp_attempts=grasp_attempts,
        search_every_frames=search_every_frames,
        right_hand_fold_wps=right_hand_fold,
        wrist_plan=wrist_plan,
        prefer_executable=prefer_executable,
        grasps_see_the_hand=grasps_see_the_hand,
        user_corrects_depth=user_corrects_depth,
    )
    if method == "byogg":
        from byogg.components import registries

        regs = registries()
        for stage, spec in stages.items():
            regs[stage].create(
                spec.name, **spec.params
            )  # unknown names, bad weights fail here, before any trial
    path, _ = run_trials(
        cfg,
        n_subjects=subjects,
        trials_per_object=trials_per_object,
        seed=seed,
        out=out,
        workers=workers,
        progress=not no_progress and sys.stderr.isatty(),
        video_trials=tuple(videos),
    )
    for r in summary_table(read_trials(path)):
        click.echo(
            f"{r['method']}: {r['n_success']}/{r['n_trials']} successes, GSR {r['gsr_overall']:.2f}, "
            f"AGT {r['agt_mean_s']:.2f} +- {r['agt_std_s']:.2f} s"
        )
    click.echo(f"trials: {path}")
