"""Which executor runs a batch of units, and with what resources (:class:`ExecutorConfig`)."""

from __future__ import annotations

from dataclasses import dataclass

from byogg.validate import check_int, check_one_of, check_positive, fail

__all__ = ["DATA_MODES", "EXECUTORS", "ExecutorConfig"]

EXECUTORS = ("local", "ray")
#: Where a Ray worker's files go: ``shared`` (the worker writes into OUT, a path every node sees),
#: ``driver`` (the worker returns the files' bytes, the driver writes them), ``auto`` (shared when the
#: cluster is this machine alone, else driver).
DATA_MODES = ("auto", "shared", "driver")


@dataclass(frozen=True)
class ExecutorConfig:
    """How the units of a batch are run. None of it changes what the units write.

    Attributes:
        kind: ``"local"`` (processes on this machine) or ``"ray"`` (tasks on a Ray cluster; the ``cluster``
            extra).
        workers: local processes (1 = in this process); with Ray and no ``ray_address``, the CPUs of the
            local cluster started for the run; ignored with ``ray_address`` (the cluster's own CPUs).
        ray_address: a running cluster (``"HOST:PORT"``, ``"auto"`` or ``"ray://HOST:10001"``); None starts a
            local one bound to 127.0.0.1 for the run and stops it at the end.
        data: where a Ray worker's files go (:data:`DATA_MODES`).
        cpus_per_task: CPUs a Ray task reserves.
        gpus_per_task: GPUs a Ray task reserves (0: none; e.g. 1 for depth evaluation on a GPU node).
        max_retries: times a unit is run again when its worker process dies (Ray: the task's
            ``max_retries``; local: the pool is restarted). An exception raised by a unit is never retried.
    """

    kind: str = "local"
    workers: int = 2
    ray_address: str | None = None
    data: str = "auto"
    cpus_per_task: float = 1.0
    gpus_per_task: float = 0.0
    max_retries: int = 3

    def __post_init__(self) -> None:
        check_one_of("executor", self.kind, EXECUTORS)
        check_int("workers", self.workers, min_value=1)
        check_one_of("ray data", self.data, DATA_MODES)
        check_positive("cpus_per_task", self.cpus_per_task)
        check_positive("gpus_per_task", self.gpus_per_task, allow_zero=True)
        check_int("max_retries", self.max_retries, min_value=0)
        if self.ray_address is not None and (not isinstance(self.ray_address, str) or not self.ray_address.strip()):
            fail("ray_address", "None or 'HOST:PORT', 'auto' or 'ray://HOST:PORT'", self.ray_address)
        if self.kind == "local" and (self.ray_address is not None or self.gpus_per_task > 0):
            fail("ray_address/gpus_per_task", "only with the ray executor", (self.ray_address, self.gpus_per_task))
