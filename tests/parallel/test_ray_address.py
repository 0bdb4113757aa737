"""``--ray-address`` of a running cluster: another process's command joins it, on loopback only."""

from __future__ import annotations

import ipaddress
import os
import subprocess
import sys
import time

import pytest

pytest.importorskip("mujoco")
psutil = pytest.importorskip("psutil")


def _files(root) -> dict[str, bytes]:
    return {p.relative_to(root).as_posix(): p.read_bytes() for p in sorted(root.rglob("*")) if p.is_file()}


def _listening(procs) -> set[str]:
    """The addresses the processes listen on (TCP)."""
    found = set()
    for p in procs:
        try:
            for c in p.net_connections(kind="tcp"):
                if c.status == psutil.CONN_LISTEN:
                    found.add(c.laddr.ip)
        except psutil.Error:
            continue
    return found


def test_a_command_joins_a_running_loopback_cluster(cluster, tmp_path):
    address = cluster.get_runtime_context().gcs_address
    assert address.startswith("127.0.0.1:")
    env = {k: v for k, v in os.environ.items() if k != "RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER"}  # set by byogg itself
    args = [sys.executable, "-m", "byogg.cli.main", "synth", "depth-dataset", "--n", "4", "--seed", "2", "--size",
            "80", "60", "--views-per-scene", "2", "--max-objects", "2", "--no-progress"]
    subprocess.run([*args, "--out", str(tmp_path / "local")], env=env, check=True, capture_output=True)
    cmd = subprocess.Popen([*args, "--out", str(tmp_path / "ray"), "--executor", "ray", "--ray-address", address,
                            "--ray-data", "driver"], env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    listening = set()
    deadline = time.monotonic() + 150
    while cmd.poll() is None and time.monotonic() < deadline:
        listening |= _listening([psutil.Process(), *psutil.Process().children(recursive=True)])
        time.sleep(0.2)
    if cmd.poll() is None:
        cmd.kill()
    _, err = cmd.communicate()
    assert cmd.returncode == 0, err[-2000:]
    assert _files(tmp_path / "ray") == _files(tmp_path / "local")
    assert listening and all(ipaddress.ip_address(ip.removeprefix("::ffff:")).is_loopback for ip in listening), listening
