"""``byogg up LAUNCH.toml``: start the nodes of one machine (``byogg.nodes.up`` has the launch file's format)."""

from __future__ import annotations

from pathlib import Path

import click

from byogg.nodes.up import Supervisor, load_launch


@click.command("up")
@click.argument("launch_file", type=click.Path(path_type=Path))
def up_cmd(launch_file: Path) -> None:
    """Start the nodes of LAUNCH_FILE on this machine: the perception node (restarted when it crashes), then the
    control node and the view; the session is the control node's (its exit code is this command's).

    \b
    LAUNCH_FILE (TOML):
      [net]         hand, endpoint (default tcp/127.0.0.1:7447), zenoh_config
      [perception]  config, args, restart (default true), max_restarts, ready_timeout_s
      [control]     config, args (required table)
      [view]        args
    """
    launch = load_launch(launch_file)
    code = Supervisor(launch).run()
    if code:
        click.get_current_context().exit(code)
