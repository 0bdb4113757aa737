"""The executor options shared by the batch commands: ``--executor local|ray``, ``--ray-address``, ``--ray-data``.

``byogg sim trials``, ``byogg synth sequences|depth-dataset`` and ``byogg eval pipeline|depth|odometry``
take them; the results do not depend on them (docs/cluster.md).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import click

from byogg.parallel import DATA_MODES, EXECUTORS, ExecutorConfig

__all__ = ["executor_config", "executor_options"]


def executor_options(f: Callable[..., Any]) -> Callable[..., Any]:
    """Add ``--executor``, ``--ray-address`` and ``--ray-data`` (parameters ``executor``, ``ray_address``,
    ``ray_data``)."""
    f = click.option(
        "--ray-data", type=click.Choice(list(DATA_MODES)), default="auto", show_default=True,
        help="ray: where the workers' files go: shared (they write OUT, a path every node mounts), driver (they "
        "send the files back and this process writes them), auto (shared when the cluster is this machine).",
    )(f)
    f = click.option(
        "--ray-address", default=None, metavar="ADDR",
        help="ray: a running cluster (HOST:PORT of its head, 'auto', or ray://HOST:10001); default: a local one "
        "on 127.0.0.1 started for this run.",
    )(f)
    f = click.option(
        "--executor", type=click.Choice(list(EXECUTORS)), default="local", show_default=True,
        help="local: worker processes here (--workers); ray: one task per unit on a Ray cluster (the cluster "
        "extra). The results are the same.",
    )(f)
    return f


def executor_config(executor: str, ray_address: str | None, ray_data: str, *, workers: int,
                    gpus_per_task: float = 0.0) -> ExecutorConfig:
    """The :class:`ExecutorConfig` of the options.

    Raises:
        ConfigError: ``--ray-address`` or ``--gpus-per-task`` with ``--executor local``.
    """
    return ExecutorConfig(kind=executor, workers=workers, ray_address=ray_address, data=ray_data,
                          gpus_per_task=gpus_per_task)
