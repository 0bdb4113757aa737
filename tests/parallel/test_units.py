"""byogg.parallel without Ray: units, their files in place or through the driver, local workers, retries."""

from __future__ import annotations

import json
import os
import signal
import sys
from pathlib import Path

import pytest

import byogg.parallel.units as U
from byogg.errors import ConfigError, MissingDependencyError
from byogg.parallel import ExecutorConfig, Unit, marker_exists, run_units
from byogg.parallel.ray_cluster import connect
from byogg.parallel.units import execute, store


def write_part(args, root: Path) -> int:
    """A unit: ``parts/p<i>.json`` (its marker) and ``side/<i>.txt``; value i * i."""
    i = int(args)
    (root / "parts").mkdir(parents=True, exist_ok=True)
    (root / "side").mkdir(parents=True, exist_ok=True)
    (root / "side" / f"{i}.txt").write_text(f"side {i}")
    (root / "parts" / f"p{i}.json").write_text(json.dumps({"i": i}))
    return i * i


def write_folder(args, root: Path) -> str:
    """A unit whose marker is a folder: ``seq_<i>/a.txt`` and ``seq_<i>/sub/b.bin``."""
    d = root / f"seq_{args}"
    (d / "sub").mkdir(parents=True)
    (d / "a.txt").write_text("a")
    (d / "sub" / "b.bin").write_bytes(bytes(range(7)))
    return d.name


def raise_on_three(args, root: Path) -> int:
    if args == 3:
        raise ValueError("unit three refuses")
    return write_part(args, root)


def die_once(args, root: Path) -> int:
    """Kills its own process the first time unit 2 runs (a flag file under root says it did)."""
    flag = root / "died.flag"
    if args == 2 and not flag.exists():
        flag.write_text("x")
        os.kill(os.getpid(), signal.SIGKILL)
    return write_part(args, root)


def _files(root: Path) -> dict[str, bytes]:
    return {p.relative_to(root).as_posix(): p.read_bytes() for p in sorted(root.rglob("*")) if p.is_file()}


def test_driver_mode_gives_the_files_shared_mode_writes(tmp_path):
    for fn, marker in ((write_part, "parts/p5.json"), (write_folder, "seq_5")):
        u = Unit(key="u5", fn=fn, args=5, marker=marker)
        shared = tmp_path / f"shared_{fn.__name__}"
        value, none = execute(u, str(shared), "shared")
        assert none is None and marker_exists(shared, u)
        value2, files = execute(u, str(tmp_path / "unused"), "driver")
        assert value2 == value and not (tmp_path / "unused").exists()
        assert files == _files(shared)
        driver = tmp_path / f"driver_{fn.__name__}"
        store(driver, u, files)
        assert _files(driver) == _files(shared)
        assert not any(".partial" in p.name for p in driver.rglob("*"))


def test_store_writes_the_marker_last(tmp_path, monkeypatch):
    u = Unit(key="u1", fn=write_part, args=1, marker="parts/p1.json")
    _, files = execute(u, "", "driver")
    order = []
    real = U._write
    monkeypatch.setattr(U, "_write", lambda path, data: order.append(path.name) or real(path, data))
    store(tmp_path, u, files)
    assert order == ["1.txt", "p1.json"]


def test_store_replaces_an_old_marker_folder(tmp_path):
    u = Unit(key="u2", fn=write_folder, args=2, marker="seq_2")
    (tmp_path / "seq_2").mkdir()
    (tmp_path / "seq_2" / "stale.txt").write_text("old")
    store(tmp_path, u, execute(u, "", "driver")[1])
    assert sorted(_files(tmp_path)) == ["seq_2/a.txt", "seq_2/sub/b.bin"]


@pytest.mark.parametrize("workers", [1, 2])
def test_local_values_in_unit_order(tmp_path, workers):
    units = [Unit(key=f"u{i}", fn=write_part, args=i, marker=f"parts/p{i}.json") for i in range(5)]
    values = run_units(units, tmp_path, ExecutorConfig(workers=workers), progress=False)
    assert list(values.items()) == [(f"u{i}", i * i) for i in range(5)]
    assert all(marker_exists(tmp_path, u) for u in units)


def test_an_exception_in_a_worker_ends_the_batch_naming_the_unit(tmp_path):
    units = [Unit(key=f"unit {i}", fn=raise_on_three, args=i, marker=f"parts/p{i}.json") for i in range(2, 6)]
    with pytest.raises(ValueError, match="unit three refuses") as info:
        run_units(units, tmp_path, ExecutorConfig(workers=2, max_retries=3), progress=False)
    note = "\n".join(info.value.__notes__)
    assert "in unit 3, in a worker process" in note and "raise_on_three" in note  # the worker's traceback


def test_a_dead_local_worker_is_replaced_and_the_batch_completes(tmp_path):
    units = [Unit(key=f"u{i}", fn=die_once, args=i, marker=f"parts/p{i}.json") for i in range(4)]
    values = run_units(units, tmp_path, ExecutorConfig(workers=2, max_retries=1), progress=False)
    assert (tmp_path / "died.flag").exists()
    assert values == {f"u{i}": i * i for i in range(4)}
    assert sorted(p.name for p in (tmp_path / "parts").iterdir()) == [f"p{i}.json" for i in range(4)]


def test_a_worker_that_dies_more_often_than_retried_ends_the_batch(tmp_path):
    units = [Unit(key=f"u{i}", fn=die_once, args=i, marker=f"parts/p{i}.json") for i in range(4)]
    with pytest.raises(RuntimeError, match="a worker process died 1 times"):
        run_units(units, tmp_path, ExecutorConfig(workers=2, max_retries=0), progress=False)


def test_executor_config_checks():
    with pytest.raises(ConfigError, match="executor"):
        ExecutorConfig(kind="slurm")
    with pytest.raises(ConfigError, match="ray data"):
        ExecutorConfig(kind="ray", data="nfs")
    with pytest.raises(ConfigError, match="only with the ray executor"):
        ExecutorConfig(kind="local", ray_address="127.0.0.1:6379")
    with pytest.raises(ConfigError, match="workers"):
        ExecutorConfig(workers=0)
    with pytest.raises(ValueError, match="unique"):
        run_units([Unit("a", write_part, 1, "x"), Unit("a", write_part, 2, "y")], "/nonexistent", progress=False)


def test_ray_missing_names_the_extra(monkeypatch):
    monkeypatch.setitem(sys.modules, "ray", None)  # import ray -> ImportError
    with pytest.raises(MissingDependencyError, match=r"byogg\[cluster\]"):
        with connect(ExecutorConfig(kind="ray")):
            pass
