"""A depth data set at the training size: the arrays ``byogg train depth`` would make on loading, written once.

``byogg.training.data.DepthFolder`` resizes every image to the training size when it loads a folder (colour
with :func:`byogg.depth.tiny.resize_rgb`, depth by nearest neighbour in whole millimetres). This script writes
those same arrays as a folder of that size (lossless PNGs, the intrinsics scaled alike), so a training run
that is stopped and resumed every few minutes does not decode the full-size images each time; training on
the small folder gives the same arrays as on the full-size one (``tests/depth/test_depth_downsize_script.py``).

    python scripts/depth_downsize.py data/depth/train_proc3_3000 data/depth/train_proc3_3000_160 --size 160 120
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
from pathlib import Path

import cv2
import numpy as np

from byogg.depth.tiny import resize_rgb
from byogg.io.calibration import write_intrinsics
from byogg.io.images import write_rgb
from byogg.io.sequence import open_depth_dataset


def downsize(src: Path, dst: Path, size_wh: tuple[int, int]) -> int:
    """Write ``dst`` (``rgb/``, ``depth/``, ``intrinsics.txt``, ``meta.json``) at ``size_wh``; returns images made."""
    seq = open_depth_dataset(src)
    w, h = size_wh
    for sub in ("rgb", "depth"):
        (dst / sub).mkdir(parents=True, exist_ok=True)
    made = 0
    for i in range(len(seq)):
        stem = seq.rgb_paths[i].stem
        out_rgb, out_depth = dst / "rgb" / f"{stem}.png", dst / "depth" / f"{stem}.png"
        if out_rgb.exists() and out_depth.exists():
            continue
        rgb, depth = seq.read(i)
        mm = np.round(depth * 1000.0).astype(np.uint16)
        if (w, h) != (mm.shape[1], mm.shape[0]):
            mm = cv2.resize(mm, size_wh, interpolation=cv2.INTER_NEAREST)
        tmp = dst / "depth" / f".{stem}.tmp.png"
        cv2.imwrite(str(tmp), mm)
        os.replace(tmp, out_depth)
        tmp = dst / "rgb" / f".{stem}.tmp.png"
        write_rgb(tmp, resize_rgb(rgb, size_wh))
        os.replace(tmp, out_rgb)
        made += 1
    write_intrinsics(dst / "intrinsics.txt", seq.intrinsics.scaled(w, h))
    meta = {"downsized_from": str(src), "size_wh": [w, h], "n_images": len(seq)}
    if (src / "meta.json").is_file():
        meta["source_meta"] = json.loads((src / "meta.json").read_text())
    (dst / "meta.json").write_text(json.dumps(meta, indent=1))
    if (src / "scenes").is_dir() and not (dst / "scenes").exists():
        shutil.copytree(src / "scenes", dst / "scenes")
    return made


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("src", type=Path)
    ap.add_argument("dst", type=Path)
    ap.add_argument("--size", type=int, nargs=2, default=(160, 120), metavar=("W", "H"))
    args = ap.parse_args()
    n = downsize(args.src, args.dst, tuple(args.size))
    print(f"{args.dst}: {n} new images at {args.size[0]}x{args.size[1]}")


if __name__ == "__main__":
    main()
