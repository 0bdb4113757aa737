"""``byogg live``: drive a hand from a camera and an EMG source in real time (``docs/live.md``)."""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Any

import click

from byogg.io.outputs import check_out_dir
from byogg.io.toml import toml_text
from byogg.live.config import build_live_config, live_config_table
from byogg.live.session import run_session

CONFIG_HEADER = """byogg live configuration, complete (every component's parameters resolved).
Run it again: byogg live --config FILE"""


def session_summary_lines(summary: dict[str, Any]) -> list[str]:
    """A few lines a person reads after the session."""
    f = summary.get("frames", {})
    lines = []
    attempts = summary.get("attempts", [])
    statuses: dict[str, int] = {}
    for a in attempts:
        statuses[a["status"]] = statuses.get(a["status"], 0) + 1
    lines.append(f"attempts: {len(attempts)}" + (f" ({', '.join(f'{k} {v}' for k, v in statuses.items())})"
                                                  if statuses else ""))
    lines.append(f"frames: {f.get('processed', 0)} processed, {f.get('dropped', 0)} dropped "
                 f"({summary.get('frames_skipped', 0)} of them by the worker's queue)")

    def ms(key: str) -> str:
        v = summary.get(key, {})
        if v.get("p50") is None:
            return "-"
        return f"p50 {v['p50']:.1f} ms, p99 {v['p99']:.1f} ms"

    lines.append(f"loop (frame received to processed): {ms('loop_ms')}; capture to command: "
                 f"{ms('capture_to_command_ms')}")
    for s in summary.get("safe_states", []):
        lines.append(f"safe state at {s['t_s']:.2f} s: {s['reason']} {s['detail']}")
    return lines


@click.command("live")
@click.option("--config", "config_path", default=None, type=click.Path(path_type=Path),
              help="TOML configuration: the run tables ([pipeline], [controller], [trigger]) and [live] "
              "(sources, hand, rates, watchdog times, record, view).")
@click.option("--camera", default=None, help="Camera source (see `byogg list camera`), e.g. uvc, realsense, folder.")
@click.option("--emg", default=None, help="EMG source (see `byogg list emg`), e.g. lsl, serial, keyboard, csv.")
@click.option("--hand", default=None, help="Hand driver (see `byogg list prosthesis`); default: simulated.")
@click.option("--record", default=None, type=click.Path(path_type=Path),
              help="Record the session to this (absent or empty) folder.")
@click.option("--view", default=None, help="'none', 'rerun' (spawn a viewer: needs a display), 'rerun:FILE.rrd' or "
              "a running viewer's URL 'rerun+http://HOST:PORT/proxy'.")
@click.option("--depth", default=None, help="Depth estimator (see `byogg list depth`); default: sensor.")
@click.option("--grasps", default=None, help="Grasp generator; default: antipodal.")
@click.option("--odometry", default=None, help="Odometry; default: anchored.")
@click.option("--seed", default=None, type=int, help="Random seed (point-cloud and grasp sampling).")
@click.option("--max-attempts", default=None, type=int, help="End the session after this many attempts.")
@click.option("--duration", "duration_s", default=None, type=float,
              help="No new attempt after this many seconds; the session ends once the hand is idle.")
@click.option("--status/--no-status", default=None, help="The one-line console status (default on).")
@click.option("--set", "overrides", multiple=True, metavar="KEY=VALUE",
              help="Set any key of the configuration, e.g. --set live.camera_stall_s=1.0 (repeatable; after "
              "--config and the options above).")
@click.option("--trials", default=None, type=int,
              help="With the sim camera, EMG and hand: how many of the study's trials the simulated user does "
              "(their rows go to trials.csv, in the --record folder when there is one). The study's pipeline, "
              "trigger and controller are the defaults then: a key the file, an option or --set gives wins.")
@click.option("--print-config", is_flag=True, help="Print the complete configuration and exit (nothing opens).")
def live_cmd(config_path: Path | None, camera: str | None, emg: str | None, hand: str | None, record: Path | None,
             view: str | None, depth: str | None, grasps: str | None, odometry: str | None, seed: int | None,
             max_attempts: int | None, duration_s: float | None, status: bool | None, overrides: tuple[str, ...],
             trials: int | None, print_config: bool) -> None:
    """Run the controller live: the camera's newest frame every tick, the EMG trigger, perception in a
    worker, commands to the hand, the safe state on every fault. Ctrl-C sends the hand home and ends
    (exit code 130; SIGTERM 143; a fault that ends the session 1)."""
    cfg = build_live_config(config_path, camera=camera, emg=emg, hand=hand, record=record, view=view, depth=depth,
                            grasps=grasps, odometry=odometry, seed=seed, max_attempts=max_attempts,
                            duration_s=duration_s, status=status, trials=trials, overrides=overrides)
    if print_config:
        click.echo(toml_text(live_config_table(cfg), header=CONFIG_HEADER), nl=False)
        return
    if cfg.live.record is not None:
        check_out_dir(cfg.live.record, what="--record")
    outcome = run_session(cfg, status_stream=sys.stderr)
    for line in session_summary_lines(outcome.summary):
        click.echo(line)
    if cfg.live.record is not None:
        click.echo(f"recorded: {cfg.live.record}/ (replay: byogg run {cfg.live.record} --out OUT)")
    if outcome.exit_code:
        click.get_current_context().exit(outcome.exit_code)
