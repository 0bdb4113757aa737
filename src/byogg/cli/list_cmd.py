"""``byogg list [REGISTRY]``: every registered component (pipeline stages, EMG triggers, hand drivers, live
camera and EMG sources, gaze recorders, fixation filters), the extra each needs, and its config defaults."""

from __future__ import annotations

import dataclasses

import click

import byogg.live.sim  # noqa: F401  (registers the sim camera, EMG source and hand)
import byogg.live.sources  # noqa: F401  (registers the live sources that replay recordings: folder, csv)
from byogg.components import all_registries


def _default(f: dataclasses.Field) -> object:
    if f.default is not dataclasses.MISSING:
        return f.default
    if f.default_factory is not dataclasses.MISSING:
        return f.default_factory()
    return "(required)"


@click.command("list")
@click.argument("registry", required=False, type=click.Choice(sorted(all_registries())))
@click.option("--params/--no-params", default=False, help="Show each component's parameters and defaults.")
def list_cmd(registry: str | None, params: bool) -> None:
    """Show the registered components of every registry (or of REGISTRY: depth, grasps, odometry, hand,
    trigger, prosthesis, camera, emg, ...) and which extra each needs."""
    for name, reg in all_registries().items():
        if registry and name != registry:
            continue
        click.echo(f"{name}:")
        for comp in reg.names():
            e = reg.entry(comp)
            extra = e.extra or "core"
            status = "ok" if reg.available(comp) else f"missing: pip install 'byogg[{e.extra}]'"
            click.echo(f"  {comp:<20} [{extra}] {status:<10}  {e.summary}")
            if params and e.config_cls is not None:
                for f in dataclasses.fields(e.config_cls):
                    click.echo(f"      {f.name} = {_default(f)!r}")
