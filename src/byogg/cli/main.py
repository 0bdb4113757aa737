"""The single ``byogg`` console script.

Known errors (:class:`byogg.errors.ByoggError`) print one line and exit with code 2 (bad input,
configuration or usage) or 1 (anything else byogg raised on purpose); unknown exceptions show
the full traceback.
"""

from __future__ import annotations

import logging
import sys

import click

from byogg import __version__
from byogg.cli.analyze_cmd import analyze
from byogg.cli.demo_cmd import demo_cmd
from byogg.cli.depth_cmd import depth_cmd
from byogg.cli.eval_cmd import eval_group
from byogg.cli.list_cmd import list_cmd
from byogg.cli.run_cmd import run_cmd
from byogg.cli.sim_cmd import sim_group
from byogg.cli.synth import synth
from byogg.cli.train_cmd import train_group
from byogg.errors import (
    ByoggError,
    ConfigError,
    InputError,
    MissingDependencyError,
    UnknownComponentError,
    WeightsError,
)

_USAGE_ERRORS = (ConfigError, InputError, UnknownComponentError, MissingDependencyError, WeightsError)


@click.group(context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(__version__, prog_name="byogg")
@click.option("-v", "--verbose", count=True, help="More log output (-v info, -vv debug).")
def cli(verbose: int) -> None:
    """byogg: shared-autonomy grasping for a prosthetic hand (eye-in-hand camera, metric depth,
    grasp generator, visual odometry, Hannes wrist/finger mapping)."""
    level = logging.WARNING if verbose == 0 else (logging.INFO if verbose == 1 else logging.DEBUG)
    logging.basicConfig(level=level, format="%(levelname)s %(name)s: %(message)s")


for _command in (
    analyze,
    demo_cmd,
    depth_cmd,
    eval_group,
    list_cmd,
    run_cmd,
    sim_group,
    synth,
    train_group,
):
    cli.add_command(_command)


def main(argv: list[str] | None = None) -> int:
    """Entry point; returns the exit code."""
    try:
        cli.main(args=argv, prog_name="byogg", standalone_mode=False)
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
    return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
