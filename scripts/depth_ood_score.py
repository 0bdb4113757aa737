"""Can the ``tiny`` depth network tell that a frame is unlike its training images? Two scores, their rates.

For every image of each folder (depth-dataset or sequence layout; ground truth not needed) the script
computes two out-of-distribution scores of the ``tiny`` component (its weights, its input size):

* ``flip``: the disagreement of the network with itself, the median over the pixels (every other one each
  way) of ``|log d(image) - log mirror(d(mirrored image))|`` (the two halves of ``flip_average``'s batch;
  :attr:`byogg.depth.tiny.TinyDepth.last_flip_disagreement`, what the component's caution tests). On its own
  renders the network is near mirror-symmetric; on an image it does not understand the two guesses part.
* ``spread``: the spread of the prediction, the interquartile range of ``log d`` over the pixels (a frame
  of one plain surface far away, or a room, gives a spread unlike a tabletop's).

The threshold of each score is the ``--quantile`` (0.95) of its values on the first folder (the reference:
the own-world frames, e.g. the handcam validation set); the script prints, for every folder, the fraction
of its frames above each threshold (the caution's rate: on the other own-world folders it is the false
alarm rate, on real frames the detection rate), and with ``--json`` writes every value.

    python scripts/depth_ood_score.py data/depth/val data/depth/test REAL/gqcnn REAL/7scenes --limit 300
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from byogg.depth.tiny import TinyDepth, TinyDepthConfig
from byogg.io.sequence import open_depth_dataset, open_sequence


def scores(est: TinyDepth, image_rgb_u8: np.ndarray, K) -> dict[str, float]:
    """The two scores of one image (module docstring); ``flip`` is the component's own."""
    d = est.predict_array(image_rgb_u8, K)
    q75, q25 = np.percentile(np.log(np.maximum(d, 1e-3)), [75, 25])
    return {"flip": float(est.last_flip_disagreement), "spread": float(q75 - q25)}


def folder_scores(est: TinyDepth, folder: Path, limit: int) -> list[dict[str, float]]:
    try:
        seq = open_depth_dataset(folder)
    except Exception:  # noqa: BLE001  a sequence without depth/ is fine here
        seq = open_sequence(folder)
    n = min(len(seq), limit) if limit else len(seq)
    idx = np.linspace(0, len(seq) - 1, n).round().astype(int) if n < len(seq) else np.arange(n)
    return [scores(est, seq.read(int(i))[0], seq.intrinsics) for i in idx]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("folders", type=Path, nargs="+", help="the first is the reference (own-world frames)")
    ap.add_argument("--weights", default=None)
    ap.add_argument("--limit", type=int, default=0, help="at most N images per folder, evenly spaced (0 = all)")
    ap.add_argument("--quantile", type=float, default=0.95)
    ap.add_argument("--json", type=Path, default=None)
    args = ap.parse_args()
    est = TinyDepth(TinyDepthConfig(weights=args.weights, caution_flip_disagreement=1e9))  # scores, no warning
    per = {str(f): folder_scores(est, f, args.limit) for f in args.folders}
    ref = per[str(args.folders[0])]
    thr = {s: float(np.quantile([r[s] for r in ref], args.quantile)) for s in ("flip", "spread")}
    print(f"thresholds (quantile {args.quantile} of {args.folders[0]}): " +
          ", ".join(f"{s} {v:.4f}" for s, v in thr.items()))
    print(f"{'folder':<50} {'images':>6} {'flip median':>11} {'> thr':>6} {'spread median':>13} {'> thr':>6} {'either':>6}")
    for f, rows in per.items():
        fl = np.array([r["flip"] for r in rows])
        sp = np.array([r["spread"] for r in rows])
        either = (fl > thr["flip"]) | (sp > thr["spread"])
        print(f"{f[-50:]:<50} {len(rows):>6} {np.median(fl):>11.4f} {np.mean(fl > thr['flip']):>6.2f} "
              f"{np.median(sp):>13.4f} {np.mean(sp > thr['spread']):>6.2f} {np.mean(either):>6.2f}")
    if args.json:
        args.json.write_text(json.dumps({"thresholds": thr, "quantile": args.quantile, "scores": per}, indent=1))


if __name__ == "__main__":
    main()
