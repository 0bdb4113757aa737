"""A local Ray cluster for the ray executor's tests: 2 CPUs, no dashboard, no usage statistics, 127.0.0.1 only.

Ray on Linux advertises the machine's outward address unless ``RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER=0`` is set
before ``ray`` is imported; it is set here, at collection, before any test module imports ray.
"""

from __future__ import annotations

import os

import pytest

os.environ.setdefault("RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER", "0")
os.environ.setdefault("RAY_USAGE_STATS_ENABLED", "0")


@pytest.fixture(scope="module")
def cluster():
    """The ``ray`` module, connected to a loopback cluster of 2 CPUs started for the test module."""
    ray = pytest.importorskip("ray")
    ray.init(num_cpus=2, include_dashboard=False, _node_ip_address="127.0.0.1", configure_logging=False)
    try:
        assert ray.util.get_node_ip_address() == "127.0.0.1"
        assert all(n["NodeManagerAddress"] == "127.0.0.1" for n in ray.nodes())
        yield ray
    finally:
        ray.shutdown()
