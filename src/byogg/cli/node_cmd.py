"""``byogg node perception|control|view``: byogg's nodes on zenoh (``docs/nodes.md``).

Every node talks only to the endpoints it is given (``--listen``, ``--connect``; multicast scouting off), under
``byogg/<hand-name>/``; TLS and access control come from ``--zenoh-config FILE``.
"""

from __future__ import annotations

import logging
import signal
import sys
import threading
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import click

from byogg.cli.live_cmd import CONFIG_HEADER, live_cmd, session_summary_lines
from byogg.components import registries
from byogg.errors import ConfigError
from byogg.io.outputs import check_out_dir
from byogg.io.toml import apply_overrides, read_toml, toml_text
from byogg.live.config import LiveConfig, build_live_config, live_config_table
from byogg.live.safety import EXIT_CODES
from byogg.live.session import run_session
from byogg.live.view_target import parse_view
from byogg.net.link import PerceptionLink, close_shared_links, shared_link
from byogg.net.remote import RemoteConfig
from byogg.net.session import DEFAULT_PORT, NetConfig
from byogg.nodes.control import StreamPublisher, link_watchdog, remote_overrides
from byogg.nodes.perception import PerceptionSettings, run_perception_node
from byogg.nodes.view import run_view
from byogg.run.config import override_components, stage_specs

logger = logging.getLogger(__name__)

_LOCAL = f"tcp/127.0.0.1:{DEFAULT_PORT}"


def _net_options(fn: Any) -> Any:
    for opt in reversed([
        click.option("--listen", multiple=True, metavar="ENDPOINT", help="Listen on this endpoint, e.g. "
                     "tcp/192.168.1.20:7447 (repeatable)."),
        click.option("--connect", multiple=True, metavar="ENDPOINT", help="Connect to this endpoint, e.g. "
                     "tcp/192.168.1.20:7447 (repeatable; retried while it is down)."),
        click.option("--zenoh-config", default=None, type=click.Path(path_type=Path),
                     help="A zenoh configuration file (JSON5): TLS, authentication, access control."),
        click.option("--hand-name", default="hannes", show_default=True,
                     help="The hand in the key expressions (byogg/<hand-name>/...)."),
    ]):
        fn = opt(fn)
    return fn


def _net(listen: tuple[str, ...], connect: tuple[str, ...], zenoh_config: Path | None, hand_name: str) -> NetConfig:
    return NetConfig(hand=hand_name, listen=tuple(listen), connect=tuple(connect),
                     zenoh_config=str(zenoh_config) if zenoh_config is not None else "")


@contextmanager
def _stop_on_signals(stop: threading.Event) -> Iterator[dict[str, int]]:
    """SIGINT/SIGTERM set ``stop``; the dict gets the exit code (130 / 143)."""
    code: dict[str, int] = {}
    previous = {}

    def handler(signum: int, _frame: Any) -> None:
        code.setdefault("exit", EXIT_CODES.get(signal.Signals(signum).name, 128 + signum))
        stop.set()

    for sig in (signal.SIGINT, signal.SIGTERM):
        previous[sig] = signal.signal(sig, handler)
    try:
        yield code
    finally:
        for sig, old in previous.items():
            signal.signal(sig, old)


@click.group("node")
def node_group() -> None:
    """byogg's nodes on zenoh: perception (depth and grasps for control nodes), control (the live loop with
    perception remote), view (the streams in rerun)."""


# -- perception --------------------------------------------------------------------------------------------
def _perception_specs(config_path: Path | None, depth: str | None, grasps: str | None,
                      overrides: tuple[str, ...]) -> dict[str, Any]:
    data = read_toml(config_path) if config_path is not None else {}
    doc = apply_overrides(data, overrides)
    table = doc.get("pipeline", {})
    if not isinstance(table, dict):
        raise ConfigError(f"{config_path}: [pipeline]: expected a table")
    names = {s: (None if n == "none" else n) for s, n in (("depth", depth), ("grasps", grasps))}
    table = override_components({k: v for k, v in table.items() if k in ("depth", "grasps")},
                                {s: n for s, n in names.items() if n is not None})
    specs = stage_specs(table)
    return {s: (None if (depth if s == "depth" else grasps) == "none" else specs[s]) for s in ("depth", "grasps")}


@node_group.command("perception")
@click.option("--config", "config_path", default=None, type=click.Path(path_type=Path),
              help="A run or live configuration: its [pipeline.depth] and [pipeline.grasps] are served.")
@click.option("--depth", default=None, help="Depth estimator to serve (byogg list depth); 'none': no depth "
              "service. Default: the file's, else sensor.")
@click.option("--grasps", default=None, help="Grasp generator to serve (byogg list grasps, plug-ins included); "
              "'none': no grasp service. Default: the file's, else antipodal.")
@click.option("--set", "overrides", multiple=True, metavar="KEY=VALUE",
              help="Set a key of the configuration, e.g. --set pipeline.grasps.params.n_candidates=400.")
@_net_options
@click.option("--heartbeat-period", "heartbeat_period_s", default=0.05, show_default=True, type=float,
              help="Seconds between this node's heartbeats.")
def perception_cmd(config_path: Path | None, depth: str | None, grasps: str | None, overrides: tuple[str, ...],
                   listen: tuple[str, ...], connect: tuple[str, ...], zenoh_config: Path | None, hand_name: str,
                   heartbeat_period_s: float) -> None:
    """Serve D0 and grasps to control nodes (queryables byogg/<hand-name>/perception/depth and .../grasps).

    Listens on tcp/127.0.0.1:7447 unless --listen or --connect is given. Prints one line when it serves;
    Ctrl-C ends it (exit code 130; SIGTERM 143)."""
    specs = _perception_specs(config_path, depth, grasps, overrides)
    if not listen and not connect:
        listen = (_LOCAL,)
    settings = PerceptionSettings(_net(listen, connect, zenoh_config, hand_name), specs["depth"], specs["grasps"],
                                  heartbeat_period_s=heartbeat_period_s)
    stop = threading.Event()

    def ready(server: Any) -> None:
        served = ", ".join(f"{s}={spec.name}" for s, spec in specs.items() if spec is not None)
        where = ", ".join([f"listening on {e}" for e in settings.net.listen] + [f"connecting to {e}"
                                                                                 for e in settings.net.connect])
        click.echo(f"perception node ready: {served} on byogg/{hand_name}/perception ({where})")
        sys.stdout.flush()

    with _stop_on_signals(stop) as code:
        final = run_perception_node(settings, stop=stop, ready=ready)
    click.echo(f"perception node: {final}")
    if code.get("exit"):
        click.get_current_context().exit(code["exit"])


# -- control -----------------------------------------------------------------------------------------------
def _file_stages(config_path: Path | None) -> dict[str, Any]:
    data = read_toml(config_path) if config_path is not None else {}
    pipeline = data.get("pipeline", {})
    return {s: pipeline.get(s) for s in ("depth", "grasps")} if isinstance(pipeline, dict) else {}


def _remote_link(cfg: LiveConfig, fallback: NetConfig, heartbeat_period_s: float) -> tuple[PerceptionLink, bool]:
    """The shared link of the session's ``remote`` components (the first one's), or one for ``fallback``; and
    whether any stage is remote."""
    regs = registries()
    p = cfg.run.pipeline
    for stage, spec in (("depth", p.depth), ("grasps", p.grasps)):
        if spec.name == "remote":
            rc: RemoteConfig = regs[stage].make_config("remote", spec.params)
            return shared_link(rc.net, heartbeat_period_s=rc.heartbeat_period_s), True
    return shared_link(fallback, heartbeat_period_s=heartbeat_period_s), False


def _control_params() -> list[click.Parameter]:
    extra = [
        click.Option(["--listen"], multiple=True, metavar="ENDPOINT", help="Listen on this endpoint too (repeatable)."),
        click.Option(["--connect"], multiple=True, metavar="ENDPOINT",
                     help=f"The perception node's endpoint (repeatable; default {_LOCAL})."),
        click.Option(["--zenoh-config"], default=None, type=click.Path(path_type=Path),
                     help="A zenoh configuration file (JSON5): TLS, authentication, access control."),
        click.Option(["--hand-name"], default=None, help="The hand in the key expressions (default hannes)."),
        click.Option(["--budget", "budget_s"], default=None, type=float,
                     help="The remote components' time budget per request, seconds (default 2)."),
        click.Option(["--heartbeat-timeout", "heartbeat_timeout_s"], default=None, type=float,
                     help="The perception node is lost after this long without a heartbeat (default 0.25 s)."),
        click.Option(["--image-encoding"], default=None, type=click.Choice(["raw", "png", "jpeg"]),
                     help="How the remote depth's frame travels (default raw)."),
        click.Option(["--publish/--no-publish"], default=True, help="Publish the streams (camera, pose, grasps, "
                     "state, commands) on zenoh (default on)."),
        click.Option(["--image-hz"], default=10.0, type=float, show_default=True,
                     help="The most camera images published a second."),
    ]
    return [p for p in live_cmd.params] + extra


def _control(**kw: Any) -> None:
    """The real-time part of byogg live, with depth and grasps from a perception node (the remote components,
    unless --depth/--grasps or the file name others). Every byogg live option works here too."""
    net_kw = {k: kw.pop(k) for k in ("listen", "connect", "zenoh_config", "hand_name")}
    budget_s, hb_timeout_s = kw.pop("budget_s"), kw.pop("heartbeat_timeout_s")
    image_encoding, publish, image_hz = kw.pop("image_encoding"), kw.pop("publish"), kw.pop("image_hz")
    config_path, print_config = kw.pop("config_path"), kw.pop("print_config")
    in_file = _file_stages(config_path)
    for stage in ("depth", "grasps"):  # the option, else the file's, else remote
        if kw[stage] is None and in_file.get(stage) is None:
            kw[stage] = "remote"
    # the options given go to every remote stage (the others keep the file's params or the defaults)
    given = {"connect": net_kw["connect"], "listen": net_kw["listen"], "hand": net_kw["hand_name"],
             "zenoh_config": None if net_kw["zenoh_config"] is None else str(net_kw["zenoh_config"]),
             "timeout_s": budget_s, "heartbeat_timeout_s": hb_timeout_s, "image_encoding": image_encoding}
    given = {k: v for k, v in given.items() if v not in (None, ())}
    stages = {s: kw[s] or (in_file.get(s) or {}).get("name", "") for s in ("depth", "grasps")}
    overrides = (*remote_overrides(stages, given), *kw.pop("overrides"))
    net = NetConfig(hand=given.get("hand", "hannes"), listen=tuple(given.get("listen", ())),
                    connect=tuple(given.get("connect", (_LOCAL,))), zenoh_config=given.get("zenoh_config", ""))
    cfg = build_live_config(config_path, **kw, overrides=overrides)
    if print_config:
        click.echo(toml_text(live_config_table(cfg), header=CONFIG_HEADER.replace("byogg live", "byogg node control")),
                   nl=False)
        return
    if cfg.live.record is not None:
        check_out_dir(cfg.live.record, what="--record")
    link, remote = _remote_link(cfg, net, 0.05)
    if remote and not link.watch.wait_alive(0.5, 5.0):
        logger.warning("no perception node heard from yet (connect %s); a trigger before one is up ends in the "
                       "safe state", list(link.net.connect))
    try:
        observers = [StreamPublisher(link.session, link.net.hand, image_hz=image_hz)] if publish else []
        watchdog = link_watchdog(cfg, link) if remote else None  # a lost node or link mid-approach: safe state
        outcome = run_session(cfg, observers=observers, status_stream=sys.stderr,
                              watchdogs=[watchdog] if watchdog is not None else [])
        st = link.stats()
    finally:
        close_shared_links()
    for line in session_summary_lines(outcome.summary):
        click.echo(line)
    click.echo("perception link: " + ", ".join(f"{k} {int(st.get(k, 0))}" for k in
                                               ("requests", "replies", "timeouts", "late", "lost"))
               + f", dropped {st['dropped'] or 0}")
    if cfg.live.record is not None:
        click.echo(f"recorded: {cfg.live.record}/ (replay: byogg run {cfg.live.record} --out OUT)")
    if outcome.exit_code:
        click.get_current_context().exit(outcome.exit_code)


control_cmd = click.Command("control", callback=_control, params=_control_params(), help=_control.__doc__,
                            short_help="The live loop with perception from a perception node.")
node_group.add_command(control_cmd)


# -- view --------------------------------------------------------------------------------------------------
@node_group.command("view")
@_net_options
@click.option("--view", "view_spec", default="rerun", show_default=True,
              help="'rerun' (a viewer here: needs a display), 'rerun:FILE.rrd', or 'rerun+http://HOST:PORT/proxy'.")
@click.option("--duration", "duration_s", default=None, type=float, help="End after this many seconds.")
def view_cmd(listen: tuple[str, ...], connect: tuple[str, ...], zenoh_config: Path | None, hand_name: str,
             view_spec: str, duration_s: float | None) -> None:
    """Show a control node's streams in rerun: the camera, its pose, the grasps, the state, the commands.

    Connects to tcp/127.0.0.1:7447 unless --listen or --connect is given (the control node's --listen)."""
    target = parse_view(view_spec, "--view")
    if not listen and not connect:
        connect = (_LOCAL,)
    stop = threading.Event()
    with _stop_on_signals(stop) as code:
        final = run_view(_net(listen, connect, zenoh_config, hand_name), target, stop=stop, duration_s=duration_s,
                         ready=lambda v: (click.echo(f"view node ready: byogg/{hand_name}/*"), sys.stdout.flush()))
    click.echo(f"view node: {final}")
    if code.get("exit"):
        click.get_current_context().exit(code["exit"])
