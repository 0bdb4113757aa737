"""How a depth component holds up when the images look different: blur, gamma, JPEG, sharpening, less colour,
and a narrower field of view.

Frames from another renderer or a real camera differ from the training renders in exactly these ways (optics,
tone curve, compression, post-processing, lens). For each perturbation the script runs the component on every
sampled image of a depth dataset (``byogg synth depth-dataset`` layout) and prints delta1 and AbsRel over the
valid band, pooled over the pixels as ``byogg eval depth`` does, and the median over the images of the median
``log(pred / gt)`` (the bias of the scale). The field of view is narrowed by a centre crop with the intrinsics
cropped alike (a longer lens on the same sensor), the ground truth cropped with it. docs/results/depth.md quotes it.

    python scripts/depth_robustness.py data/depth/test --model tiny --limit 100
    python scripts/depth_robustness.py data/depth/test --model tiny --weights runs/tiny_depth_s6/model.onnx
"""

from __future__ import annotations

import argparse
from collections.abc import Callable
from pathlib import Path

import cv2
import numpy as np

from byogg.cli.depth_cmd import make_estimator
from byogg.eval.depth import DepthBand, aggregate_metrics, depth_metrics
from byogg.geometry.camera import Intrinsics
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


def centre_crop(img: np.ndarray, gt: np.ndarray, K: Intrinsics, zoom: float):
    """The centre ``1 / zoom`` of an image, its ground truth and its intrinsics (same focal length, in pixels)."""
    h, w = gt.shape
    cw, ch = int(round(w / zoom)), int(round(h / zoom))
    x0, y0 = (w - cw) // 2, (h - ch) // 2
    Kc = Intrinsics(fx=K.fx, fy=K.fy, cx=K.cx - x0, cy=K.cy - y0, width_px=cw, height_px=ch)
    win = np.s_[y0 : y0 + ch, x0 : x0 + cw]
    return np.ascontiguousarray(img[win]), np.ascontiguousarray(gt[win]), Kc


ZOOMS = (1.15, 1.3, 1.6, 2.0)


def _bias(pred: np.ndarray, gt: np.ndarray, band: DepthBand) -> float:
    v = (gt > band.min_m) & (gt < band.max_m) & (pred > 0)
    return float(np.median(np.log(pred[v] / gt[v]))) if v.any() else float("nan")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("data", help="depth dataset folder (rgb/, depth/, intrinsics.txt)")
    ap.add_argument("--model", default="tiny", help="depth component (registry name)")
    ap.add_argument("--weights", default=None, help="weights file for the component")
    ap.add_argument("--limit", type=int, default=100, help="images, evenly spaced over the dataset")
    ap.add_argument("--band", type=float, nargs=2, default=(0.2, 2.0), metavar=("MIN_M", "MAX_M"))
    args = ap.parse_args()

    seq = open_depth_dataset(args.data)
    est = make_estimator(args.model, Path(args.weights) if args.weights else None)
    band = DepthBand(*args.band)
    idx = np.linspace(0, len(seq) - 1, min(args.limit, len(seq))).round().astype(int)
    names = list(PERTURBATIONS) + [f"field of view 1/{z:g}" for z in ZOOMS]
    rows: dict[str, list] = {k: [] for k in names}
    bias: dict[str, list] = {k: [] for k in names}
    for i in idx:
        img, gt = seq.read(int(i))
        cases = [(name, f(img), gt, seq.intrinsics) for name, f in PERTURBATIONS.items()]
        for name, z in zip(names[len(PERTURBATIONS) :], ZOOMS, strict=True):
            cases.append((name, *centre_crop(img, gt, seq.intrinsics, z)))
        for name, im, g, K in cases:
            frame = RgbFrame(
                image_rgb_u8=np.ascontiguousarray(im), intrinsics=K, timestamp_s=0.0, index=int(i)
            )
            pred = est.predict(frame).depth_m
            rows[name].append(depth_metrics(pred, g, band))
            bias[name].append(_bias(pred, g, band))
    print(f"{args.model} on {len(idx)} images of {args.data}, band {band.min_m}-{band.max_m} m")
    print(f"{'perturbation':20s} delta1  AbsRel  median log(pred/gt)")
    for name in names:
        a = aggregate_metrics(rows[name])
        print(f"{name:20s} {a['delta1']:.3f}   {a['abs_rel']:.3f}   {np.nanmedian(bias[name]):+.3f}")


if __name__ == "__main__":
    main()
