"""The lazily loaded subcommands of ``byogg``: every entry resolves, and ``--help`` imports none of them."""

from __future__ import annotations

import subprocess
import sys

import click
import pytest

from byogg.cli.main import COMMANDS, cli, main


@pytest.mark.parametrize("name", sorted(COMMANDS))
def test_every_entry_is_the_command_of_its_name(name: str) -> None:
    cmd = cli.get_command(click.Context(cli), name)
    assert isinstance(cmd, click.Command)
    assert cmd.name == name
    assert COMMANDS[name][1].endswith(".")


def test_unknown_command_is_a_usage_error() -> None:
    assert main(["no-such-command"]) == 2


def test_top_level_help_imports_no_subcommand() -> None:
    code = (
        "import sys; from byogg.cli.main import main; main(['--help']); "
        "print(sorted(m for m in sys.modules if m.startswith('byogg.cli.') and m != 'byogg.cli.main'))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip().splitlines()[-1] == "[]"


def test_a_commands_exit_code_is_main_s() -> None:
    @click.command("exit-seven")
    def seven() -> None:
        click.get_current_context().exit(7)

    cli.add_command(seven)
    try:
        assert main(["exit-seven"]) == 7
    finally:
        del cli.commands["exit-seven"]
