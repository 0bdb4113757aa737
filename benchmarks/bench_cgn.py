"""Speed of the ``contact_graspnet`` generator on 20 000 points: the network alone and the whole ``generate``.

Seeded tabletop cloud (a plane and three objects at 0.6-0.9 m, camera frame), NVIDIA's architecture at
its published sizes (20 000 input points, 2048/512/128 centres), random weights unless ``--weights``
(the speed does not depend on them), CPU with ``--threads`` intra-op threads (default 2), or
``--device cuda``. Reports median and IQR of the network's forward pass and of ``generate`` (z filter,
resampling, forward, selection, GraspSet), and the load average before and after (``os.getloadavg``).
On a CPU shared with other work, ``OMP_WAIT_POLICY=PASSIVE`` keeps OpenMP threads from spinning while
they wait for each other (docs/grasps.md, Speed).
Run: ``python benchmarks/bench_cgn.py [--threads 2] [--repeat 5] [--device cpu|cuda] [--weights F]``.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
import torch  # noqa: E402
from common import stats_ms, write_result  # noqa: E402

from byogg.grasp.contact_graspnet.config import ContactGraspNetConfig  # noqa: E402
from byogg.grasp.contact_graspnet.generator import ContactGraspNetGenerator  # noqa: E402
from byogg.types import PointCloud  # noqa: E402


def scene(n: int, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    k = n // 2
    table = np.stack([rng.uniform(-0.3, 0.3, k), rng.uniform(0.05, 0.15, k), rng.uniform(0.6, 0.9, k)], 1)
    m = (n - k) // 3
    box = rng.uniform([-0.2, -0.05, 0.6], [-0.1, 0.08, 0.7], (m, 3))
    th = rng.uniform(0, np.pi, m)
    cyl = np.stack([0.05 + 0.035 * np.cos(th), rng.uniform(-0.05, 0.1, m), 0.7 - 0.035 * np.sin(th)], 1)
    q = rng.normal(size=(n - k - 2 * m, 3))
    sph = np.array([0.18, 0.05, 0.75]) + 0.045 * q / np.linalg.norm(q, axis=1, keepdims=True)
    return np.concatenate([table, box, cyl, sph]).astype(np.float32)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--device", default="cpu")
    ap.add_argument("--weights", default="")
    ap.add_argument("--points", type=int, default=20000)
    args = ap.parse_args()
    torch.set_num_threads(args.threads)
    load0 = os.getloadavg()
    cfg = ContactGraspNetConfig(weights=args.weights, random_weights=not args.weights, device=args.device, num_points=args.points)
    gen = ContactGraspNetGenerator(cfg)
    pts = scene(args.points)
    x = torch.from_numpy(pts - pts.mean(0))[None].to(gen.device)
    sync = torch.cuda.synchronize if gen.device.type == "cuda" else (lambda: None)

    def forward() -> None:
        with torch.inference_mode():
            gen.net(x)
        sync()

    def generate() -> None:
        gen.generate(PointCloud(points_cam_m=pts), rng=np.random.default_rng(0))
        sync()

    res = {}
    for name, fn in (("forward", forward), ("generate", generate)):
        fn()  # warm-up
        ts = []
        for _ in range(args.repeat):
            t0 = time.perf_counter()
            fn()
            ts.append(time.perf_counter() - t0)
        res[name] = stats_ms(ts)
    n_grasps = len(gen.generate(PointCloud(points_cam_m=pts), rng=np.random.default_rng(0)))
    load1 = os.getloadavg()
    omp = os.environ.get("OMP_WAIT_POLICY", "")
    dev = torch.cuda.get_device_name(0) if gen.device.type == "cuda" else f"cpu, {args.threads} threads" + (f", OMP_WAIT_POLICY={omp}" if omp else "")
    print(f"contact_graspnet, {args.points} points, {dev}: forward median {res['forward']['median_ms']:.0f} ms "
          f"(IQR {res['forward']['iqr_ms']:.0f}), generate median {res['generate']['median_ms']:.0f} ms "
          f"(IQR {res['generate']['iqr_ms']:.0f}), {n_grasps} grasps; load {load0[0]:.1f} -> {load1[0]:.1f}")
    name = "bench_cgn" if gen.device.type == "cpu" else "bench_cgn_cuda"
    path = write_result(name, {"points": args.points, "device": dev, "threads": args.threads, "omp_wait_policy": omp,
                               "weights": args.weights or "random",
                               "load_before": load0, "load_after": load1, **res})
    print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
