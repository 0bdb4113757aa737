"""The single ``byogg`` console script.

Known errors (:class:`byogg.errors.ByoggError`) print one line and exit with code 2 (bad input,
configuration or usage) or 1 (anything else byogg raised on purpose); unknown exceptions show
the full traceback.

The subcommands load lazily: ``byogg --help`` and ``byogg list`` import only the command they
run (the grasp generator's scipy alone costs about a second of start-up on a laptop CPU). Each
entry of :data:`COMMANDS` names the module of one command and its one-line help.
"""

from __future__ import annotations

import importlib
import logging
import sys

import click

from byogg import __version__
from byogg.errors import (
    ByoggError,
    ConfigError,
    InputError,
    MissingDependencyError,
    UnknownComponentError,
    WeightsError,
)

_USAGE_ERRORS = (ConfigError, InputError, UnknownComponentError, MissingDependencyError, WeightsError)


# name -> ("module:attribute", one-line help shown by ``byogg --help`` without importing the module)
COMMANDS: dict[str, tuple[str, str]] = {
    "analyze": ("byogg.cli.analyze_cmd:analyze", "Analyses of recorded studies: cognitive load, trial results."),
    "convert": ("byogg.cli.convert_cmd:convert_group", "Convert other layouts into byogg's (public RGB-D datasets)."),
    "demo": ("byogg.cli.demo_cmd:demo_cmd", "The main job: synthesise a sequence and run the whole pipeline."),
    "depth": ("byogg.cli.depth_cmd:depth_cmd", "Metric depth PNGs for a folder of RGB images."),
    "eval": ("byogg.cli.eval_cmd:eval_group", "Evaluate the pipeline or a depth model against ground truth."),
    "list": ("byogg.cli.list_cmd:list_cmd", "Registered components, the extras they need, their defaults."),
    "live": ("byogg.cli.live_cmd:live_cmd", "Drive a hand live from a camera and EMG (safe state on every fault)."),
    "node": ("byogg.cli.node_cmd:node_group", "byogg's nodes on zenoh: perception, control, view (docs/nodes.md)."),
    "run": ("byogg.cli.run_cmd:run_cmd", "Replay a sequence (folder or video) and write the run outputs."),
    "sim": ("byogg.cli.sim_cmd:sim_group", "Closed-loop simulations with the Hannes hand in MuJoCo."),
    "synth": ("byogg.cli.synth:synth", "Synthetic data: approach sequences, RGB + metric depth pairs."),
    "train": ("byogg.cli.train_cmd:train_group", "Train, export and import depth networks."),
    "up": ("byogg.cli.up_cmd:up_cmd", "Start the nodes of a launch file on this machine (docs/nodes.md)."),
}


class LazyGroup(click.Group):
    """A click group whose subcommands are imported when run (or asked for their own help)."""

    def list_commands(self, ctx: click.Context) -> list[str]:
        return sorted(set(COMMANDS) | set(self.commands))

    def get_command(self, ctx: click.Context, cmd_name: str) -> click.Command | None:
        if cmd_name not in COMMANDS:
            return super().get_command(ctx, cmd_name)  # one added with add_command
        module, attr = COMMANDS[cmd_name][0].split(":")
        return getattr(importlib.import_module(module), attr)

    def format_commands(self, ctx: click.Context, formatter: click.HelpFormatter) -> None:
        rows = [(name, COMMANDS[name][1] if name in COMMANDS else self.commands[name].get_short_help_str())
                for name in self.list_commands(ctx)]
        with formatter.section("Commands"):
            formatter.write_dl(rows)


@click.group(cls=LazyGroup, context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(__version__, prog_name="byogg")
@click.option("-v", "--verbose", count=True, help="More log output (-v info, -vv debug).")
def cli(verbose: int) -> None:
    """byogg: shared-autonomy grasping for a prosthetic hand (eye-in-hand camera, metric depth,
    grasp generator, visual odometry, Hannes wrist/finger mapping)."""
    level = logging.WARNING if verbose == 0 else (logging.INFO if verbose == 1 else logging.DEBUG)
    logging.basicConfig(level=level, format="%(levelname)s %(name)s: %(message)s")


def main(argv: list[str] | None = None) -> int:
    """Entry point; returns the exit code."""
    try:
        rc = cli.main(args=argv, prog_name="byogg", standalone_mode=False)  # ctx.exit(code) comes back as rc
    except click.exceptions.Abort:
        click.echo("aborted", err=True)
        return 130
    except click.exceptions.Exit as exc:
        return int(exc.exit_code)
    except click.ClickException as exc:
        exc.show()
        return 2
    except ByoggError as exc:
        msg = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        click.echo(f"byogg: error: {msg}", err=True)
        return 2 if isinstance(exc, _USAGE_ERRORS) else 1
    return rc if isinstance(rc, int) else 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
