"""The ray executor on a local loopback cluster (conftest.py): the same rows and files as local workers."""

from __future__ import annotations

import csv
import io
import threading
import time

import pytest

pytest.importorskip("mujoco")
psutil = pytest.importorskip("psutil")

from byogg.geometry.camera import HANNES_640x480  # noqa: E402
from byogg.parallel import ExecutorConfig  # noqa: E402
from byogg.sim.depth_dataset import DepthDatasetConfig, generate_depth_dataset  # noqa: E402
from byogg.sim.scene import SceneConfig  # noqa: E402
from byogg.sim.trials import StudyConfig, StudySettings, TrialConfig, run_study  # noqa: E402

RAY = ExecutorConfig(kind="ray", max_retries=3)


def _study(workers: int = 2) -> StudyConfig:
    return StudyConfig(
        study=StudySettings(method="b-ssc", objects=("baseball", "small_box"), subjects=2, trials_per_object=5,
                            seed=11, workers=workers),
        trial=TrialConfig(camera=HANNES_640x480.scaled(160, 120)),
    )


def _rows_without_wall_time(path) -> str:
    """trials.csv without its ``wall_s`` column (the one field that measures the machine, not the trial)."""
    with open(path, newline="") as f:
        rows = list(csv.DictReader(f))
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=[k for k in rows[0] if k != "wall_s"], extrasaction="ignore")
    w.writeheader()
    w.writerows(rows)
    return buf.getvalue()


@pytest.fixture(scope="module")
def local_study(tmp_path_factory):
    path, _ = run_study(_study(), tmp_path_factory.mktemp("local") / "study", progress=False)
    return _rows_without_wall_time(path)


@pytest.mark.slow
def test_study_on_ray_gives_the_local_rows(cluster, local_study, tmp_path):
    path, results = run_study(_study(), tmp_path / "ray", progress=False, executor=RAY)
    assert len(results) == 20
    assert _rows_without_wall_time(path) == local_study


def _trial_processes() -> list:
    """This test's Ray worker processes running a unit now (Ray titles them ``ray::execute``)."""
    found = []
    for p in psutil.Process().children(recursive=True):
        try:
            if p.cmdline() and p.cmdline()[0].startswith("ray::execute"):
                found.append(p)
        except psutil.Error:
            continue
    return found


@pytest.mark.slow
def test_a_worker_killed_mid_study_still_gives_the_complete_rows(cluster, local_study, tmp_path):
    out = tmp_path / "killed"
    box: dict = {}

    def study() -> None:
        try:
            box["path"], box["results"] = run_study(_study(), out, progress=False, executor=RAY)
        except BaseException as exc:  # re-raised by the test below
            box["error"] = exc

    th = threading.Thread(target=study)
    th.start()
    killed = None
    deadline = time.monotonic() + 120
    while th.is_alive() and time.monotonic() < deadline and killed is None:
        parts = len(list((out / "parts").glob("trial_*.json"))) if (out / "parts").is_dir() else 0
        running = _trial_processes()
        if parts >= 2 and running:
            killed = running[0]
            killed.kill()  # SIGKILL, mid-trial
            killed.wait(10)
            box["parts_at_kill"] = parts
        time.sleep(0.05)
    th.join(180)
    assert not th.is_alive()
    if "error" in box:
        raise box["error"]
    assert killed is not None and not killed.is_running(), "no worker was killed mid-study"
    assert box["parts_at_kill"] < 20
    assert len(box["results"]) == 20
    assert _rows_without_wall_time(box["path"]) == local_study


def _files(root) -> dict[str, bytes]:
    return {p.relative_to(root).as_posix(): p.read_bytes() for p in sorted(root.rglob("*")) if p.is_file()}


@pytest.mark.parametrize("data", ["shared", "driver"])
def test_depth_dataset_on_ray_gives_the_local_files(cluster, tmp_path_factory, data):
    cfg = DepthDatasetConfig(width_px=96, height_px=72, views_per_scene=5,
                             scene=SceneConfig(n_objects_min=1, n_objects_max=3, texture_px=16,
                                               structure_texture_px=32, shadow_px=128))
    local = generate_depth_dataset(50, 4, tmp_path_factory.mktemp("dd") / "local", cfg, workers=2, progress=False)
    remote = generate_depth_dataset(50, 4, tmp_path_factory.mktemp("dd") / data, cfg, progress=False,
                                    executor=ExecutorConfig(kind="ray", data=data))
    a, b = _files(local), _files(remote)
    assert len([k for k in a if k.startswith("rgb/")]) == 50 and len([k for k in a if k.startswith("depth/")]) == 50
    assert a == b
