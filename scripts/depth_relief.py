"""Where a `tiny` checkpoint's depth error is: the support plane, the objects on it, and their relief.

For each image of a depth dataset (``byogg synth depth-dataset`` layout), at the network's input size:

* the table plane is fitted by RANSAC (6 mm inliers) to the ground-truth points; table pixels are its
  inliers, object pixels lie 2-30 cm above it (camera side);
* the predicted points of the table pixels get a least-squares plane;
* relief ratio: the median height of the object pixels above that predicted plane, after the image's
  median scale is corrected, over their true median height.

Prints the median relief ratio (and IQR), the median per-image scale error ``|log(median gt / pred)|``
and delta1 on table and on object pixels. docs/results/depth.md quotes its output for the shipped stages.

    python scripts/depth_relief.py runs/tiny_depth_s3/best.pt data/depth/test --limit 150
"""

from __future__ import annotations

import argparse

import numpy as np
import torch

from byogg.training.data import DepthFolder
from byogg.training.models import load_checkpoint
from byogg.training.tiny_net import TinyDepthNet, TinyNetConfig


def fit_plane_ransac(P: np.ndarray, rng: np.random.Generator, iters: int = 200, tol_m: float = 0.006):
    """(unit normal n, offset d) of the plane ``n . p + d = 0`` with the most inliers among ``iters`` draws."""
    best = (-1, None, None)
    for _ in range(iters):
        s = P[rng.choice(len(P), 3, replace=False)]
        n = np.cross(s[1] - s[0], s[2] - s[0])
        norm = np.linalg.norm(n)
        if norm < 1e-9:
            continue
        n /= norm
        d = -n @ s[0]
        count = int((np.abs(P @ n + d) < tol_m).sum())
        if count > best[0]:
            best = (count, n, d)
    return best[1], best[2]


def _delta1(pred: np.ndarray, gt: np.ndarray, mask: np.ndarray) -> float:
    return float((np.maximum(pred[mask] / gt[mask], gt[mask] / pred[mask]) < 1.25).mean())


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("checkpoint")
    ap.add_argument("data")
    ap.add_argument("--limit", type=int, default=150)
    ap.add_argument("--seed", type=int, default=0)
    a = ap.parse_args()
    torch.set_num_threads(1)
    ck = load_checkpoint(a.checkpoint)
    net = TinyDepthNet(TinyNetConfig(**ck["config"]["model_description"]["params"]))
    net.load_state_dict(ck["model"])
    net.eval()
    wh = tuple(ck["config"]["data"]["input_size_wh"])
    data = DepthFolder(a.data, wh, limit=a.limit)
    K = data.intrinsics
    k = torch.tensor([[K.fx, K.fy, K.cx, K.cy]], dtype=torch.float32)
    h, w = data.depth_mm[0].shape
    v, u = np.mgrid[0:h, 0:w]
    rays = np.stack([(u - K.cx) / K.fx, (v - K.cy) / K.fy, np.ones((h, w))], -1)
    rng = np.random.default_rng(a.seed)
    rows = []
    with torch.no_grad():
        for i in range(len(data)):
            x = torch.from_numpy(data.rgb_u8[i]).permute(2, 0, 1)[None].float() / 255
            pred = net(x, k)[0, 0].numpy()
            gt = data.depth_mm[i] / 1000.0
            band = (gt >= 0.2) & (gt <= 2.0)
            if band.sum() < 500:
                continue
            Pg = rays * gt[..., None]
            n, d = fit_plane_ransac(Pg[band], rng)
            if d < 0:  # normal towards the camera (the origin is on the positive side)
                n, d = -n, -d
            height = Pg @ n + d
            table = band & (np.abs(height) < 0.006)
            obj = band & (height > 0.02) & (height < 0.3)
            if obj.sum() < 30 or table.sum() < 200:
                continue
            Pp = rays * pred[..., None]
            c = Pp[table].mean(0)
            n_pred = np.linalg.svd(Pp[table] - c)[2][2]
            if n_pred @ (-c) < 0:
                n_pred = -n_pred
            scale = np.median(gt[band] / pred[band])
            relief = np.median(((Pp[obj] - c) @ n_pred) * scale) / np.median(height[obj])
            rows.append(
                (
                    relief,
                    abs(np.log(scale)),
                    _delta1(pred, gt, table),
                    _delta1(pred, gt, obj),
                    obj.sum() / band.sum(),
                )
            )
    r = np.array(rows)
    q1, q3 = np.percentile(r[:, 0], [25, 75])
    print(
        f"images {len(r)}: relief ratio median {np.median(r[:, 0]):.2f} (IQR {q1:.2f}-{q3:.2f}); "
        f"|log scale| median {np.median(r[:, 1]):.3f}; delta1 table {r[:, 2].mean():.3f}, objects "
        f"{r[:, 3].mean():.3f}; object fraction {r[:, 4].mean():.3f}"
    )


if __name__ == "__main__":
    main()
