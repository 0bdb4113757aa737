"""Latency of the torch depth models (random weights; speed does not depend on the values).

* ``dinov2_dpt`` ViT-S, the authors' network: one 640x480 frame, network input 480x640 (30x40 tokens);
* ``depth_anything_v2`` ViT-S metric: one 640x480 frame, network input 518x686 (37x49 tokens).

Timed: ``predict_image`` / ``predict_raw`` end to end (preprocessing, network, resize back to the
frame; the result comes back to the CPU, which synchronises CUDA inside the timer). CPU with
``--threads`` torch threads (2 by default), and CUDA when available.
Run: ``python benchmarks/bench_depth_torch.py [--repeat 5] [--threads 2] [--no-cuda]``.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from common import time_it, write_result  # noqa: E402

from byogg.depth import DEPTH  # noqa: E402


def _cases():
    return [
        ("dinov2_dpt", "vits 480x640", {"encoder": "vits"}, "predict_image"),
        ("depth_anything_v2", "vits 518x686", {"encoder": "vits", "variant": "metric"}, "predict_raw"),
    ]


def main() -> None:
    import torch

    ap = argparse.ArgumentParser()
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--warmup", type=int, default=1)
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--no-cuda", action="store_true")
    args = ap.parse_args()
    torch.set_num_threads(args.threads)
    img = np.random.default_rng(0).integers(0, 256, (480, 640, 3), dtype=np.uint8)
    devices = ["cpu"] + (["cuda"] if torch.cuda.is_available() and not args.no_cuda else [])
    rows = {}
    for dev in devices:
        for name, label, params, method in _cases():
            est = DEPTH.create(name, random_weights=True, device=dev, **params)
            fn = getattr(est, method)
            rep = args.repeat if dev == "cpu" else max(args.repeat, 20)
            st = time_it(lambda fn=fn: fn(img), warmup=args.warmup if dev == "cpu" else 3, repeat=rep)
            key = f"{name} {label} {dev}"
            rows[key] = {**st, "device": dev if dev == "cpu" else torch.cuda.get_device_name(0)}
            print(
                f"{key:<42} median {st['median_ms']:9.1f} ms  IQR {st['iqr_ms']:7.1f}  (n={st['n']})",
                flush=True,
            )
            del est
    data = {
        "frame": [640, 480],
        "cpu_threads": args.threads,
        "torch": torch.__version__,
        "weights": "random (speed only)",
        "results": rows,
    }
    path = write_result("bench_depth_torch", data)
    print(f"written: {path}")


if __name__ == "__main__":
    main()
