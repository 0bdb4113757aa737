"""Speed of the ``dpvo`` odometry at 640x480: frames per second in the steady state, and where the time goes.

A seeded analytic approach (``byogg.sim.analytic``, 640x480, the Hannes-like 600 px camera) through
``DPVOOdometry`` with the authors' default.yaml operating point (96 patches, lifetime 13, window 10,
buffer 120). Random weights unless ``--weights`` (the arithmetic per edge does not depend on them;
the number of edges does a little, through the keyframe removal, so it is reported); the motion
probe is off with random weights (they propose tiny flows, and every frame would be refused).
Reports the median and IQR of the ``update`` wall time and process CPU time (all threads) after
DPVO's initialisation (one network update plus two Gauss-Newton steps and the keyframe test), the
initialising frame, the encoders alone, the edges per update, the whole run's process CPU time,
and the load before and after (``os.getloadavg``). On a shared machine the wall time grows with the
others' load and the CPU time much less: read both.
Run: ``python benchmarks/bench_dpvo.py [--threads 2] [--frames 28] [--device cpu|cuda] [--weights F]``.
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

from byogg.geometry.camera import Intrinsics  # noqa: E402
from byogg.odometry.dpvo.config import DPVOConfig  # noqa: E402
from byogg.odometry.dpvo.net import normalise_image  # noqa: E402
from byogg.odometry.dpvo.odometry import DPVOOdometry  # noqa: E402
from byogg.sim.analytic import make_demo_scene, render_sequence  # noqa: E402
from byogg.types import DepthMap, RgbFrame  # noqa: E402


def frames(n: int, seed: int = 4):
    K = Intrinsics(fx=600.0, fy=600.0, cx=319.5, cy=239.5, width_px=640, height_px=480)
    demo = make_demo_scene(np.random.default_rng(seed))
    poses = demo.trajectory(np.random.default_rng(seed + 1000), n_frames=n)
    out = render_sequence(demo.scene, K, poses)
    fr = [RgbFrame(image_rgb_u8=rgb, intrinsics=K, timestamp_s=k / 30.0, index=k) for k, (rgb, _, _) in enumerate(out)]
    return fr, DepthMap.from_raw(out[0][1], K)


def _sync(device: torch.device) -> None:
    if device.type == "cuda":
        torch.cuda.synchronize()


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--frames", type=int, default=28)
    ap.add_argument("--device", default="cpu")
    ap.add_argument("--weights", default="")
    ap.add_argument("--name", default="", help="result name (default dpvo_<device>)")
    args = ap.parse_args()
    load0 = os.getloadavg()
    torch.set_num_threads(args.threads)
    cfg = DPVOConfig(weights=args.weights, random_weights=not args.weights, device=args.device, threads=args.threads,
                     motion_probe_px=2.0 if args.weights else 0.0)
    odo = DPVOOdometry(cfg)
    dev = odo.device
    seq, depth0 = frames(args.frames)
    img = normalise_image(torch.from_numpy(np.ascontiguousarray(seq[0].image_rgb_u8[..., ::-1].transpose(2, 0, 1))))
    img = img[None].to(dev)
    enc = []
    with torch.no_grad():
        for k in range(5):
            _sync(dev)
            t0 = time.perf_counter()
            odo.net.patchify(img)
            _sync(dev)
            if k >= 2:
                enc.append(time.perf_counter() - t0)
    cpu0 = time.process_time()
    odo.start(seq[0], depth0)
    steady, steady_cpu, init, edges, tracked = [], [], None, [], 0
    for f in seq[1:]:
        _sync(dev)
        t0, c0 = time.perf_counter(), time.process_time()
        r = odo.update(f)
        _sync(dev)
        dt, dc = time.perf_counter() - t0, time.process_time() - c0
        tracked += int(r.tracking_ok)
        if odo.stats.initialized and init is None:
            init = dt
        elif odo.stats.initialized:
            steady.append(dt)
            steady_cpu.append(dc)
            edges.append(odo.stats.edges)
    cpu = time.process_time() - cpu0
    load1 = os.getloadavg()
    st = stats_ms(steady)
    res = {"device": str(dev), "gpu": torch.cuda.get_device_name(0) if dev.type == "cuda" else None,
           "threads": args.threads, "size_wh": [640, 480], "patches_per_frame": cfg.patches_per_frame,
           "weights": "file" if args.weights else "random", "frames": args.frames,
           "update_after_init": st, "update_after_init_cpu": stats_ms(steady_cpu), "fps_after_init": 1e3 / st["median_ms"], "init_frame_ms": 1e3 * (init or float("nan")),
           "encoders": stats_ms(enc), "edges_median": float(np.median(edges)), "frames_tracked": tracked,
           "process_cpu_s": cpu, "loadavg_before": load0, "loadavg_after": load1, "torch": torch.__version__}
    path = write_result(args.name or f"dpvo_{dev.type}", res)
    print(f"{dev} {args.threads} threads 640x480: update after init median {st['median_ms']:.0f} ms "
          f"(IQR {st['iqr_ms']:.0f}, n={st['n']}; process CPU {res['update_after_init_cpu']['median_ms']:.0f} ms) "
          f"= {res['fps_after_init']:.2f} fps; init frame {res['init_frame_ms']:.0f} ms; "
          f"encoders {res['encoders']['median_ms']:.0f} ms; edges {res['edges_median']:.0f}; load {load0[0]:.1f} -> {load1[0]:.1f}")
    print(f"wrote {path}")


if __name__ == "__main__":
    main()
