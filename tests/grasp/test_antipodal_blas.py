"""The antipodal generator runs BLAS on one thread, and gives back the thread count it found."""

from __future__ import annotations

import numpy as np
from threadpoolctl import ThreadpoolController

from byogg.grasp.antipodal import AntipodalGraspGenerator
from byogg.grasp.antipodal.generator import one_blas_thread
from byogg.types import PointCloud


def _blas_threads() -> list[int]:
    return [lib["num_threads"] for lib in ThreadpoolController().info() if lib["user_api"] == "blas"]


def test_one_blas_thread_inside_and_restored_after() -> None:
    ctl = ThreadpoolController()
    with ctl.limit(limits=2, user_api="blas"):
        before = _blas_threads()
        with one_blas_thread():
            inside = _blas_threads()
        assert _blas_threads() == before
    assert inside and all(n == 1 for n in inside)


def test_generate_runs_with_one_blas_thread(monkeypatch) -> None:
    seen: list[list[int]] = []
    gen = AntipodalGraspGenerator()
    inner = gen._generate

    def spy(cloud, rng):
        seen.append(_blas_threads())
        return inner(cloud, rng)

    monkeypatch.setattr(gen, "_generate", spy)
    gen.generate(PointCloud(points_cam_m=np.zeros((0, 3), np.float32)), rng=np.random.default_rng(0))
    assert seen and all(n == 1 for n in seen[0])
