"""How much of a `tiny` model's depth error is each image's overall scale, on any depth dataset folder.

For the first ``--limit`` images of a ``byogg synth depth-dataset`` folder, at the frame's size (640x480) with the
estimator's defaults (flip averaging): delta1 of the prediction as it is, and after multiplying it by the image's
median ratio gt / pred over the valid band (the scale a perfect per-image correction would apply). Run it on the
training folder and on the test folder to see how well the network fits the scenes it saw against new ones
(docs/results/depth.md, stages 8 and 9). It also splits the images by their median true depth and prints, per bin, the
median per-image scale error and its median sign (bias: log(gt / pred) < 0 means predicted too far). Core install
only (onnxruntime):

    python scripts/depth_scale_gap.py runs/tiny_depth_s9/model.onnx data/depth/test --limit 150
"""

from __future__ import annotations

import argparse

import numpy as np

from byogg.depth.tiny import TinyDepth, TinyDepthConfig
from byogg.eval.depth import DepthBand, depth_metrics
from byogg.io.sequence import open_depth_dataset

DEPTH_BINS_M = ((0.0, 0.4), (0.4, 0.6), (0.6, 0.8), (0.8, 3.0))


def scale_gap(weights: str, folder: str, limit: int, band_m: tuple[float, float]) -> dict:
    """Mean per-image delta1 as predicted and median-scale corrected, the median |log(median gt / pred)|, and per
    bin of median true depth: (images, median |log scale|, median log scale)."""
    seq = open_depth_dataset(folder)
    est = TinyDepth(TinyDepthConfig(weights=weights))
    band = DepthBand(*band_m)
    raw, scaled, log_ratio, median_gt = [], [], [], []
    for i in range(min(limit, len(seq))):
        rgb, gt = seq.read(i)
        pred = est.predict_array(rgb, seq.intrinsics)
        valid = np.isfinite(gt) & (gt > band.min_m) & (gt < band.max_m) & (pred > 0)  # depth_metrics' band
        if not valid.any():
            continue  # nothing in the band: no metric, as byogg eval depth
        r = float(np.median(gt[valid] / pred[valid]))
        raw.append(depth_metrics(pred, gt, band)["delta1"])
        scaled.append(depth_metrics(pred * r, gt, band)["delta1"])
        log_ratio.append(float(np.log(r)))
        median_gt.append(float(np.median(gt[valid])))
    lr, mg = np.asarray(log_ratio), np.asarray(median_gt)
    bins = {}
    for lo, hi in DEPTH_BINS_M:
        m = (mg >= lo) & (mg < hi)
        if m.any():
            bins[f"{lo}-{hi} m"] = (int(m.sum()), float(np.median(np.abs(lr[m]))), float(np.median(lr[m])))
    return {
        "n_images": len(raw),
        "delta1": float(np.mean(raw)),
        "delta1_median_scaled": float(np.mean(scaled)),
        "median_abs_log_scale": float(np.median(np.abs(lr))),
        "by_median_depth": bins,
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("weights", help="tiny ONNX file (e.g. runs/tiny_depth_s9/model.onnx)")
    ap.add_argument("folder", help="depth dataset folder (rgb/, depth/, intrinsics.txt)")
    ap.add_argument("--limit", type=int, default=150, help="first N images (default 150)")
    ap.add_argument("--band", type=float, nargs=2, default=(0.2, 2.0), metavar=("MIN_M", "MAX_M"))
    a = ap.parse_args()
    r = scale_gap(a.weights, a.folder, a.limit, tuple(a.band))
    print(
        f"{a.folder}: {r['n_images']} images, delta1 {r['delta1']:.3f}, median-scale corrected "
        f"{r['delta1_median_scaled']:.3f}, median |log scale error| {r['median_abs_log_scale']:.3f}"
    )
    for name, (n, err, bias) in r["by_median_depth"].items():
        print(f"  median true depth {name}: {n} images, median |log scale error| {err:.3f}, bias {bias:+.3f}")


if __name__ == "__main__":
    main()
