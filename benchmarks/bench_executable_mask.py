"""Speed of the Hannes executable mask (closed form) that the pipeline computes once, on the trigger frame.

``HannesHand.executable_mask`` for N random grasps (approaches within about 60 deg of the optical axis), for
each wrist plan (``camera``: the authors' mapping, closed form; ``forearm_swing``: the swing-twist family on
the FE grid). Run: ``python benchmarks/bench_executable_mask.py [--grasps 200] [--repeat 200]``.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from common import stats_ms, write_result  # noqa: E402

from byogg.hand.hannes import WRIST_PLANS, HannesConfig, HannesHand  # noqa: E402
from byogg.types import GraspSet  # noqa: E402


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--grasps", type=int, default=200)
    ap.add_argument("--repeat", type=int, default=200)
    a = ap.parse_args()
    rng = np.random.default_rng(0)
    n = a.grasps
    ap_ = rng.normal(size=(n, 3))
    ap_ = 0.6 * ap_ / np.linalg.norm(ap_, axis=1, keepdims=True) + np.array([0.0, 0.0, 1.0])
    ap_ /= np.linalg.norm(ap_, axis=1, keepdims=True)
    b = rng.normal(size=(n, 3))
    b -= np.einsum("ij,ij->i", ap_, b)[:, None] * ap_
    b /= np.linalg.norm(b, axis=1, keepdims=True)
    gs = GraspSet(contacts_m=np.zeros((n, 3)), approaches=ap_, baselines=b, widths_m=np.full(n, 0.05),
                  scores=np.ones(n))
    T = np.eye(4)
    result = {"grasps": n}
    for plan in WRIST_PLANS:
        hand = HannesHand(HannesConfig(wrist_plan=plan))
        hand.executable_mask(gs, T)
        times = []
        for _ in range(a.repeat):
            t0 = time.perf_counter()
            hand.executable_mask(gs, T)
            times.append(time.perf_counter() - t0)
        st = stats_ms(times)
        result[plan] = st
        print(f"executable mask, {plan} plan, {n} grasps: median {st['median_ms']:.3f} ms, "
              f"IQR {st['iqr_ms']:.3f}, p95 {st['p95_ms']:.3f} over {st['n']}")
    print(f"written: {write_result('bench_executable_mask', result)}")


if __name__ == "__main__":
    main()
