"""Units as Ray tasks (the ``cluster`` extra; ``ray`` is imported only when this executor is chosen).

Each unit is one task reserving ``cpus_per_task`` CPUs (and ``gpus_per_task`` GPUs), with
``max_retries``: a task whose worker process or node dies is run again elsewhere; an exception a unit
raises is not retried and ends the batch. Workers get ``MUJOCO_GL`` (the driver's, or ``egl``) through
the task's ``runtime_env``, so each worker process makes its own EGL context. At most twice the
cluster's task slots are in flight, so the driver's memory holds few returned parts.

Connecting: a process that already called ``ray.init`` uses that cluster. Else ``ray_address`` names a
running one; without it a local cluster is started for the run, bound to 127.0.0.1 only, with no
dashboard and no usage statistics, and stopped at the end. Ray on Linux replaces 127.0.0.1 by the
machine's outward address (to listen on and to connect to) unless ``RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER=0``
is set before ``ray`` is imported; this module sets it for a local cluster and for a loopback
``ray_address``, never for another address (the driver must then be reachable from the nodes).
"""

from __future__ import annotations

import ipaddress
import logging
import os
from collections.abc import Callable, Sequence
from contextlib import contextmanager
from typing import Any

from byogg.errors import ConfigError, require_package
from byogg.parallel.config import ExecutorConfig
from byogg.parallel.local import add_worker_note
from byogg.parallel.units import Unit, execute, store

__all__ = ["connect", "run_ray"]

log = logging.getLogger(__name__)


def _is_loopback(host: str) -> bool:
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return host == "localhost"


def _host(address: str) -> str:
    """The host of ``HOST:PORT`` or ``ray://HOST:PORT`` (``auto``: itself)."""
    rest = address.split("://", 1)[-1]
    return rest.rsplit(":", 1)[0].strip("[]") if ":" in rest else rest


@contextmanager
def connect(cfg: ExecutorConfig):
    """The ``ray`` module, connected to the cluster ``cfg`` names (started for the run when it names none).

    Raises:
        MissingDependencyError: ``ray`` is not installed (the ``cluster`` extra).
        ConfigError: a local cluster that would listen beyond loopback.
    """
    os.environ.setdefault("RAY_USAGE_STATS_ENABLED", "0")
    if cfg.ray_address is None or _is_loopback(_host(cfg.ray_address)):
        os.environ.setdefault("RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER", "0")
    ray = require_package("ray", "cluster")
    if ray.is_initialized():
        yield ray
        return
    if cfg.ray_address is None:
        ray.init(num_cpus=cfg.workers, include_dashboard=False, _node_ip_address="127.0.0.1",
                 configure_logging=False)
        ip = ray.util.get_node_ip_address()
        if not _is_loopback(ip):
            ray.shutdown()
            raise ConfigError(
                f"ray executor: the local cluster would listen on {ip}, expected 127.0.0.1; set "
                "RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER=0 before ray is imported, or start one and pass --ray-address"
            )
    else:
        ray.init(address=cfg.ray_address, configure_logging=False)
    try:
        yield ray
    finally:
        ray.shutdown()


def _data_mode(ray: Any, cfg: ExecutorConfig) -> str:
    """``shared`` or ``driver``: ``auto`` is shared when every live node is this machine."""
    if cfg.data != "auto":
        return cfg.data
    here = ray.util.get_node_ip_address()
    nodes = [n for n in ray.nodes() if n.get("Alive")]
    return "shared" if all(n.get("NodeManagerAddress") == here for n in nodes) else "driver"


def _slots(ray: Any, cfg: ExecutorConfig) -> int:
    cpus = float(ray.cluster_resources().get("CPU", 1.0))
    return max(1, int(cpus // cfg.cpus_per_task))


def run_ray(units: Sequence[Unit], root: str, cfg: ExecutorConfig, *, done: Callable[[Unit, Any], None]) -> str:
    """Run ``units`` as Ray tasks, calling ``done(unit, value)`` as each ends (its files stored first).

    Returns:
        The data mode used (``"shared"`` or ``"driver"``).
    """
    with connect(cfg) as ray:
        mode = _data_mode(ray, cfg)
        task = ray.remote(execute).options(
            num_cpus=cfg.cpus_per_task,
            num_gpus=cfg.gpus_per_task,
            max_retries=cfg.max_retries,
            retry_exceptions=False,
            runtime_env={"env_vars": {"MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl")}},
        )
        limit = 2 * _slots(ray, cfg)
        queue = list(units)[::-1]
        pending: dict[Any, Unit] = {}
        try:
            while queue or pending:
                while queue and len(pending) < limit:
                    u = queue.pop()
                    pending[task.remote(u, root, mode)] = u
                ready, _ = ray.wait(list(pending), num_returns=1)
                for ref in ready:
                    u = pending.pop(ref)
                    try:
                        value, files = ray.get(ref)
                    except ray.exceptions.RayTaskError as exc:
                        raise add_worker_note(exc, u, "a Ray task") from None
                    if files is not None:
                        store(root, u, files)
                    done(u, value)
        finally:
            for ref in pending:
                ray.cancel(ref, force=True)
    return mode
