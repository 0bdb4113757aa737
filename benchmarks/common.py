"""Shared benchmark helpers: timing statistics and JSON results with machine metadata.

Method (kornia's benchmarks/README): warm up, repeat, report median and IQR, seeded inputs,
write JSON with commit, versions and machine to ``benchmarks/results/``.
"""

from __future__ import annotations

import json
import os
import platform
import subprocess
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

RESULTS = Path(__file__).resolve().parent / "results"


def stats_ms(samples_s: list[float] | np.ndarray) -> dict[str, float]:
    a = 1e3 * np.asarray(samples_s, dtype=float)
    q1, med, q3 = np.percentile(a, [25, 50, 75])
    return {"median_ms": float(med), "iqr_ms": float(q3 - q1), "p95_ms": float(np.percentile(a, 95)),
            "min_ms": float(a.min()), "n": int(a.size)}


def time_it(fn: Callable[[], Any], *, warmup: int = 2, repeat: int = 10) -> dict[str, float]:
    for _ in range(warmup):
        fn()
    ts = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        ts.append(time.perf_counter() - t0)
    return stats_ms(ts)


def metadata() -> dict[str, Any]:
    def _v(mod: str) -> str | None:
        try:
            from importlib.metadata import version

            return version(mod)
        except Exception:
            return None

    try:
        commit = subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True, text=True,
                                cwd=Path(__file__).parent, check=False).stdout.strip() or None
    except OSError:
        commit = None
    cpu = platform.processor() or ""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return {
        "commit": commit,
        "date": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
        "machine": {"cpu": cpu, "cores": os.cpu_count(), "platform": platform.platform()},
        "python": platform.python_version(),
        "versions": {m: _v(m) for m in ("byogg", "numpy", "scipy", "opencv-python-headless", "onnxruntime", "mujoco")},
    }


def write_result(name: str, data: dict[str, Any]) -> Path:
    """Write ``results/<name>.json``, or the file ``$BYOGG_BENCH_RESULT`` names (compare.py's rounds)."""
    override = os.environ.get("BYOGG_BENCH_RESULT")
    path = Path(override) if override else RESULTS / f"{name}.json"
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps({"benchmark": name, **metadata(), **data}, indent=2) + "\n")
    return path
