"""Speed of the embedded `tiny` depth estimator: one 640x480 frame -> metric DepthMap, onnxruntime CPU.

Times the whole ``predict`` (resize to the network size, network, resize back, validity mask) on
seeded frames of a SynV2-style synthetic scene when MuJoCo is there (random images otherwise), with
``threads`` intra-op threads (default 2: the issue's "2 cores"). Aim: median <= 60 ms.
Run: ``python benchmarks/bench_depth_tiny.py [--threads 2] [--repeat 50]``.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from common import stats_ms, write_result  # noqa: E402

from byogg.depth.tiny import DEFAULT_WEIGHTS, TinyDepth, TinyDepthConfig  # noqa: E402
from byogg.geometry.camera import HANNES_640x480 as K  # noqa: E402
from byogg.types import RgbFrame  # noqa: E402


def _frames(n: int) -> tuple[list[np.ndarray], str]:
    try:
        from byogg.sim.depth_dataset import DepthDatasetConfig, render_scene_views

        imgs = [
            rgb
            for v, rgb, _, _ in render_scene_views(DepthDatasetConfig(split="unknown"), 11, 0, n)
            if v >= 0
        ]
        return imgs, "synthetic SynV2-style scene (unknown objects, seed 11)"
    except Exception:  # noqa: BLE001 - no MuJoCo/EGL here: random frames time the same
        rng = np.random.default_rng(0)
        return [
            rng.integers(0, 255, (K.height_px, K.width_px, 3), dtype=np.uint8) for _ in range(n)
        ], "random"


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--repeat", type=int, default=50)
    ap.add_argument("--warmup", type=int, default=5)
    args = ap.parse_args()
    est = TinyDepth(TinyDepthConfig(threads=args.threads))
    imgs, source = _frames(4)
    frames = [RgbFrame(image_rgb_u8=im, intrinsics=K, timestamp_s=0.0, index=i) for i, im in enumerate(imgs)]
    for i in range(args.warmup):
        est.predict(frames[i % len(frames)])
    ts, net = [], []
    size = est.input_size_wh
    from byogg.depth.tiny import network_input, resize_rgb

    x, k = network_input(resize_rgb(imgs[0], size), K.scaled(*size))
    for i in range(args.repeat):
        t0 = time.perf_counter()
        est.predict(frames[i % len(frames)])
        ts.append(time.perf_counter() - t0)
        t0 = time.perf_counter()
        est.session.run(None, {"image": x, "intrinsics": k})
        net.append(time.perf_counter() - t0)
    n_bytes = DEFAULT_WEIGHTS.stat().st_size
    data = {
        "resolution": [K.width_px, K.height_px],
        "network_input_wh": list(size),
        "threads": args.threads,
        "frames": source,
        "predict": stats_ms(ts),
        "network_only": stats_ms(net),
        "weights_mb": n_bytes / 1e6,
        "target": {"predict_median_ms": 60.0},
        "note": "2-core CPU shared with other jobs; numbers are upper bounds of an idle machine",
    }
    path = write_result("bench_depth_tiny", data)
    p = data["predict"]
    print(
        f"tiny depth 640x480 ({size[0]}x{size[1]} network input, {args.threads} threads): median {p['median_ms']:.1f} ms, "
        f"IQR {p['iqr_ms']:.1f}, p95 {p['p95_ms']:.1f} ms over {p['n']} frames "
        f"(network alone {data['network_only']['median_ms']:.1f} ms); weights {data['weights_mb']:.1f} MB"
    )
    print(f"written: {path}")


if __name__ == "__main__":
    main()
