"""``byogg list [STAGE]``: registered components, their extras and config defaults."""

from __future__ import annotations

import dataclasses

import click

from byogg.components import registries


@click.command("list")
@click.argument("stage", required=False, type=click.Choice(["depth", "grasps", "odometry", "hand"]))
@click.option("--params/--no-params", default=False, help="Show each component's parameters and defaults.")
def list_cmd(stage: str | None, params: bool) -> None:
    """Show the registered components of every stage (or of STAGE) and which extra each needs."""
    for name, reg in registries().items():
        if stage and name != stage:
            continue
        click.echo(f"{name}:")
        for comp in reg.names():
            e = reg.entry(comp)
            extra = e.extra or "core"
            status = "ok" if reg.available(comp) else f"missing: pip install 'byogg[{e.extra}]'"
            click.echo(f"  {comp:<20} [{extra}] {status:<10}  {e.summary}")
            if params and e.config_cls is not None:
                for f in dataclasses.fields(e.config_cls):
                    default = f.default if f.default is not dataclasses.MISSING else (
                        f.default_factory() if f.default_factory is not dataclasses.MISSING else "(required)"  # type: ignore[misc]
                    )
                    click.echo(f"      {f.name} = {default!r}")
