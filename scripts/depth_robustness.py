"""How a depth component holds up when the images look different: blur, gamma, JPEG, sharpening, less colour.

Frames from another renderer or a real camera differ from the training renders in exactly these ways (optics,
tone curve, compression, post-processing). For each perturbation the script runs the component on every
sampled image of a depth dataset (``byogg synth depth-dataset`` layout) and prints delta1 and AbsRel over the
valid band, pooled over the pixels as ``byogg eval depth`` does. docs/depth.md quotes its output.

    python scripts/depth_robustness.py data/depth/test --model tiny --limit 100
    python scripts/depth_robustness.py data/depth/test --model tiny --weights runs/tiny_depth_s6/model.onnx
"""

from __future__ import annotations

import argparse
from collections.abc import Callable

import cv2
import numpy as np

from byogg.components import registries
from byogg.eval.depth import DepthBand, aggregate_metrics, depth_metrics
from byogg.io.sequence import open_depth_dataset
from byogg.types import RgbFrame

Perturbation = Callable[[np.ndarray], np.ndarray]


def _gamma(g: float) -> Perturbation:
    lut = (255.0 * (np.arange(256) / 255.0) ** g + 0.5).astype(np.uint8)
    return lambda im: lut[im]


def _jpeg(quality: int) -> Perturbation:
    def f(im: np.ndarray) -> np.ndarray:
        ok, buf = cv2.imencode(".jpg", im[..., ::-1], [cv2.IMWRITE_JPEG_QUALITY, quality])
        return cv2.imdecode(buf, cv2.IMREAD_COLOR)[..., ::-1]

    return f


def _blur(sigma_px: float) -> Perturbation:
    return lambda im: cv2.GaussianBlur(im, (0, 0), sigma_px)


def _sharpen(im: np.ndarray) -> np.ndarray:
    b = cv2.GaussianBlur(im, (0, 0), 1.5).astype(np.float32)
    return np.clip(im + 0.8 * (im - b), 0, 255).astype(np.uint8)


def _half_saturation(im: np.ndarray) -> np.ndarray:
    g = cv2.cvtColor(cv2.cvtColor(im, cv2.COLOR_RGB2GRAY), cv2.COLOR_GRAY2RGB)
    return (0.5 * im.astype(np.float32) + 0.5 * g + 0.5).astype(np.uint8)


def _half_resolution(im: np.ndarray) -> np.ndarray:
    h, w = im.shape[:2]
    small = cv2.resize(im, (w // 2, h // 2), interpolation=cv2.INTER_AREA)
    return cv2.resize(small, (w, h), interpolation=cv2.INTER_LINEAR)


PERTURBATIONS: dict[str, Perturbation] = {
    "none": lambda im: im,
    "blur sigma 1 px": _blur(1.0),
    "blur sigma 2 px": _blur(2.0),
    "gamma 0.7": _gamma(0.7),
    "gamma 1.4": _gamma(1.4),
    "JPEG quality 60": _jpeg(60),
    "sharpened": _sharpen,
    "half saturation": _half_saturation,
    "half resolution": _half_resolution,
}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("data", help="depth dataset folder (rgb/, depth/, intrinsics.txt)")
    ap.add_argument("--model", default="tiny", help="depth component (registry name)")
    ap.add_argument("--weights", default=None, help="weights file for the component")
    ap.add_argument("--limit", type=int, default=100, help="images, evenly spaced over the dataset")
    ap.add_argument("--band", type=float, nargs=2, default=(0.2, 2.0), metavar=("MIN_M", "MAX_M"))
    args = ap.parse_args()

    seq = open_depth_dataset(args.data)
    est = registries()["depth"].create(args.model, **({"weights": args.weights} if args.weights else {}))
    band = DepthBand(*args.band)
    idx = np.linspace(0, len(seq) - 1, min(args.limit, len(seq))).round().astype(int)
    rows: dict[str, list] = {k: [] for k in PERTURBATIONS}
    for i in idx:
        img, gt = seq.read(int(i))
        for name, f in PERTURBATIONS.items():
            frame = RgbFrame(
                image_rgb_u8=np.ascontiguousarray(f(img)),
                intrinsics=seq.intrinsics,
                timestamp_s=0.0,
                index=int(i),
            )
            rows[name].append(depth_metrics(est.predict(frame).depth_m, gt, band))
    print(f"{args.model} on {len(idx)} images of {args.data}, band {band.min_m}-{band.max_m} m")
    print(f"{'perturbation':18s} delta1  AbsRel")
    for name, r in rows.items():
        a = aggregate_metrics(r)
        print(f"{name:18s} {a['delta1']:.3f}   {a['abs_rel']:.3f}")


if __name__ == "__main__":
    main()
