"""Run a batch of units with the chosen executor, with one progress bar over the whole batch."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

from tqdm import tqdm

from byogg.parallel.config import ExecutorConfig
from byogg.parallel.local import run_local
from byogg.parallel.ray_cluster import run_ray
from byogg.parallel.units import Unit

__all__ = ["run_units"]


def run_units(
    units: Sequence[Unit],
    root: str | Path,
    executor: ExecutorConfig | None = None,
    *,
    progress: bool = True,
    desc: str = "units",
    unit: str = "it",
    total: int | None = None,
    initial: int = 0,
) -> dict[str, Any]:
    """Run ``units`` (their files under ``root``) and return each one's value by key, in the order of ``units``.

    The bar counts ``Unit.size``; ``total`` and ``initial`` (default: the units' sizes, 0) let a resumed
    batch show the units already done. The values and files do not depend on the executor, the number of
    workers or the order in which units finish.

    Raises:
        Exception: the first exception any unit raises (with a note naming the unit and its worker's
            traceback); the other units are stopped.
        MissingDependencyError: the ray executor without the ``cluster`` extra.
    """
    executor = executor or ExecutorConfig()
    keys = [u.key for u in units]
    if len(set(keys)) != len(keys):
        raise ValueError("run_units: unit keys must be unique")
    values: dict[str, Any] = {}
    bar = tqdm(total=sum(u.size for u in units) + initial if total is None else total, initial=initial,
               desc=desc, unit=unit, disable=not progress, dynamic_ncols=True)

    def done(u: Unit, value: Any) -> None:
        values[u.key] = value
        bar.update(u.size)

    try:
        if units:
            if executor.kind == "ray":
                run_ray(units, str(root), executor, done=done)
            else:
                run_local(units, str(root), workers=executor.workers, max_retries=executor.max_retries, done=done)
    finally:
        bar.close()
    return {k: values[k] for k in keys}
