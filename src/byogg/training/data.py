"""Reading a depth-dataset folder for training, and the augmentations.

Folder layout (``byogg synth depth-dataset``, the sequence contract of docs/design.md): ``rgb/*.png|jpg``, ``depth/*.png``
(uint16 mm, 0 = no value, same stem), ``intrinsics.txt`` (one camera for all images of a folder); read and
checked by :func:`byogg.io.sequence.open_depth_dataset`. Folders of different cameras train together: each
image keeps its folder's intrinsics, scaled to the training size.
Images are resized once to the training size with the same function the ``tiny`` component uses
(:func:`byogg.depth.tiny.resize_rgb`; depth by nearest neighbour) and kept in memory.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np
from tqdm import tqdm

from byogg.depth.tiny import resize_rgb
from byogg.errors import InputError
from byogg.geometry.camera import Intrinsics
from byogg.io.sequence import open_depth_dataset
from byogg.validate import check_positive, check_range, check_unit_interval

__all__ = ["DepthFolder", "AugmentConfig", "augment", "list_pairs"]


def list_pairs(root: str | Path) -> list[tuple[Path, Path]]:
    """(rgb, depth) file pairs of a dataset folder, sorted by name.

    Raises:
        InputError: no ``rgb/`` or ``depth/`` folder, no images, an image without its depth file, images of
            different sizes, or a missing/bad ``intrinsics.txt`` (:func:`byogg.io.sequence.open_depth_dataset`).
    """
    seq = open_depth_dataset(root)
    return list(zip(seq.rgb_paths, seq.depth_paths, strict=True))


class DepthFolder:
    """All pairs of one or more dataset folders at ``size_wh``, in memory (the folders in the given order).

    Attributes:
        rgb_u8: (N, h, w, 3) uint8.
        depth_mm: (N, h, w) uint16 millimetres (0 = no value).
        cameras: each folder's camera at ``size_wh`` (the resized images'), in the order of the folders.
        camera_index: (N,) int, the camera of each image (an index into ``cameras``).
        names: file stems.

    Raises:
        InputError: a folder :func:`byogg.io.sequence.open_depth_dataset` rejects.
    """

    def __init__(
        self,
        root: str | Path | Sequence[str | Path],
        size_wh: tuple[int, int],
        limit: int | None = None,
        progress: bool = False,
    ) -> None:
        roots = [root] if isinstance(root, (str, Path)) else list(root)
        if not roots:
            raise InputError("depth dataset: no folder given")
        seqs = [open_depth_dataset(r) for r in roots]
        w, h = size_wh
        self.cameras: tuple[Intrinsics, ...] = tuple(seq.intrinsics.scaled(w, h) for seq in seqs)
        items = [(seq, i) for seq in seqs for i in range(len(seq))]
        n = min(len(items), limit) if limit else len(items)
        self.camera_index = np.repeat(np.arange(len(seqs)), [len(seq) for seq in seqs])[:n]
        self.rgb_u8 = np.empty((n, h, w, 3), np.uint8)
        self.depth_mm = np.empty((n, h, w), np.uint16)
        self.names = [seq.rgb_paths[i].stem for seq, i in items[:n]]
        desc = "loading " + "+".join(Path(r).name for r in roots)
        for k in tqdm(range(n), desc=desc, disable=not progress, unit="img"):
            seq, i = items[k]
            rgb, depth = seq.read(i)  # depth/ is required; sizes checked, errors name the file
            self.rgb_u8[k] = resize_rgb(rgb, size_wh)
            mm = np.round(depth * 1000.0).astype(np.uint16)
            self.depth_mm[k] = (
                cv2.resize(mm, size_wh, interpolation=cv2.INTER_NEAREST)
                if (w, h) != (mm.shape[1], mm.shape[0])
                else mm
            )

    def __len__(self) -> int:
        return len(self.names)

    def item(self, i: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Image (h, w, 3) uint8, depth (h, w) float32 metres, intrinsics (4,) float32 ``fx fy cx cy``."""
        K = self.cameras[self.camera_index[i]]
        return (
            self.rgb_u8[i],
            self.depth_mm[i].astype(np.float32) / 1000.0,
            np.array([K.fx, K.fy, K.cx, K.cy], np.float32),
        )


@dataclass(frozen=True)
class AugmentConfig:
    """Training augmentations (each drawn per sample).

    Attributes:
        p_flip: probability of a horizontal flip (cx is mirrored).
        brightness: image scaled by a factor in [1 - b, 1 + b].
        contrast: deviation from the mean scaled by [1 - c, 1 + c].
        saturation: deviation from the grey image scaled by [1 - s, 1 + s].
        channel_gain: each RGB channel scaled by [1 - g, 1 + g] (white balance).
        noise_std: Gaussian pixel noise (0-255 units).
        p_zoom: probability of a zoom crop (changes the focal length: teaches the focal rescaling).
        max_zoom: largest zoom factor (crop of 1 / zoom of the image, resized back).
        p_blur: probability of a Gaussian blur (defocus, a soft lens), at the training size.
        max_blur_px: the blur's largest standard deviation, pixels of the training size (drawn uniformly).
        gamma: the tone curve ``x ** g`` with ``log g`` uniform in [-gamma, +gamma] (another camera's
            transfer curve or exposure; 0 = off).
    """

    p_flip: float = 0.5
    brightness: float = 0.3
    contrast: float = 0.3
    saturation: float = 0.3
    channel_gain: float = 0.08
    noise_std: float = 3.0
    p_zoom: float = 0.3
    max_zoom: float = 1.25
    p_blur: float = 0.0
    max_blur_px: float = 1.0
    gamma: float = 0.0

    def __post_init__(self) -> None:
        for name in ("p_flip", "p_zoom", "brightness", "contrast", "saturation", "channel_gain", "p_blur"):
            check_unit_interval(f"augment.{name}", getattr(self, name))
        check_positive("augment.noise_std", self.noise_std, allow_zero=True)
        check_positive("augment.max_blur_px", self.max_blur_px)
        check_range("augment.gamma", self.gamma, 0.0, 1.0)
        check_range("augment.max_zoom", self.max_zoom, 1.0)


def augment(
    rgb: np.ndarray, depth_m: np.ndarray, K: np.ndarray, cfg: AugmentConfig, rng: np.random.Generator
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """One augmented copy of a sample (same sizes): zoom crop, flip, blur, colour jitter, tone curve, noise.

    Blur and the tone curve draw random numbers only when they are enabled, so a config without them keeps
    the random stream of the other augmentations unchanged.

    Args:
        rgb: (h, w, 3) uint8; depth_m: (h, w) float32 metres; K: (4,) ``fx fy cx cy`` of that image.
        cfg: the augmentations. rng: the random source.

    Returns:
        ``rgb`` (h, w, 3) float32 in [0, 1], ``depth_m`` (h, w) float32, ``K`` (4,) float32.
    """
    h, w = depth_m.shape
    K = K.astype(np.float64).copy()
    if cfg.p_zoom > 0 and rng.random() < cfg.p_zoom and cfg.max_zoom > 1:
        z = rng.uniform(1.0, cfg.max_zoom)
        cw, ch = w / z, h / z
        x0, y0 = rng.uniform(0, w - cw), rng.uniform(0, h - ch)
        M = np.array(
            [[z, 0, -x0 * z], [0, z, -y0 * z]], np.float64
        )  # crop pixel edges map to [0, w] x [0, h]
        # pixel centres: u' + 0.5 = z (u + 0.5 - x0)
        M[:, 2] += 0.5 * (z - 1)
        rgb = cv2.warpAffine(rgb, M, (w, h), flags=cv2.INTER_LINEAR, borderMode=cv2.BORDER_REFLECT)
        depth_m = cv2.warpAffine(
            depth_m, M, (w, h), flags=cv2.INTER_NEAREST, borderMode=cv2.BORDER_CONSTANT, borderValue=0
        )
        K[0] *= z
        K[1] *= z
        K[2] = z * (K[2] + 0.5 - x0) - 0.5
        K[3] = z * (K[3] + 0.5 - y0) - 0.5
    if rng.random() < cfg.p_flip:
        rgb = rgb[:, ::-1]
        depth_m = depth_m[:, ::-1]
        K[2] = (w - 1) - K[2]
    x = rgb.astype(np.float32)
    if cfg.p_blur and rng.random() < cfg.p_blur:
        x = cv2.GaussianBlur(x, (0, 0), float(rng.uniform(0.3, max(0.3, cfg.max_blur_px))))
    if cfg.brightness:
        x *= rng.uniform(1 - cfg.brightness, 1 + cfg.brightness)
    if cfg.contrast:
        m = x.mean()
        x = (x - m) * rng.uniform(1 - cfg.contrast, 1 + cfg.contrast) + m
    if cfg.saturation:
        grey = x.mean(axis=2, keepdims=True)
        x = (x - grey) * rng.uniform(1 - cfg.saturation, 1 + cfg.saturation) + grey
    if cfg.channel_gain:
        x *= rng.uniform(1 - cfg.channel_gain, 1 + cfg.channel_gain, size=3).astype(np.float32)
    if cfg.gamma:
        g = np.float32(np.exp(rng.uniform(-cfg.gamma, cfg.gamma)))
        x = 255.0 * (np.clip(x, 0, 255) * np.float32(1 / 255)) ** g
    if cfg.noise_std:
        x += np.float32(cfg.noise_std) * rng.standard_normal(size=x.shape, dtype=np.float32)
    x = np.clip(x, 0, 255) * np.float32(1 / 255)
    return np.ascontiguousarray(x), np.ascontiguousarray(depth_m, dtype=np.float32), K.astype(np.float32)
