"""Depth map -> point cloud for the grasp generator (the paper's Methods).

Pipeline of the authors' grasper (``GraspEstimator.extract_point_clouds`` +
``regularize_pc_point_count``), reimplemented as one pure function:

1. unproject every valid pixel ``(u, v)`` of the depth map D0 with the pinhole intrinsics:
   ``X = (u - cx) d / fx``, ``Y = (v - cy) d / fy``, ``Z = d`` (depth is z-depth, metres);
2. crop to the workspace with *strict* bounds (authors' defaults): ``0 < Z < 2``,
   ``|X| < 0.5``, ``|Y| < 0.5`` m. Depth networks clamp at 2 m, so the strict ``Z`` test also
   removes saturated far pixels;
3. optionally drop the hand that carries a palm camera (``hand_max_depth_m`` > 0, :func:`hand_mask`):
   the parts of D0 nearer than that which reach the image border, grown by ``hand_margin_px``, and any
   pixels the caller marks (``exclude_mask``: a hand mask from calibration or segmentation);
4. keep ``n = 20 000`` pixels drawn **without replacement** with probability
   ``p_i = softmax(1 / z_i)`` (``"inv_depth_mass"``: near points, i.e. the objects, are
   favoured; a point at 0.3 m weighs e^(3.33 - 1) ~ 10 times one at 1 m) or uniformly.

CONVENTIONS: camera frame OpenCV (x right, y down, z forward), metres; pixel
``(u, v) = (column, row)``, the centre of the top-left pixel is ``(0, 0)``.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass

import cv2
import numpy as np
from numpy.typing import NDArray

from byogg.errors import ShapeError
from byogg.types import DepthMap, PointCloud
from byogg.validate import check_int, check_one_of, check_positive, check_range, fail

__all__ = ["CloudConfig", "depth_to_cloud", "hand_mask", "sample_pixels", "SAMPLING_MODES"]

log = logging.getLogger(__name__)

SAMPLING_MODES = ("inv_depth_mass", "uniform")


@dataclass(frozen=True, slots=True, kw_only=True)
class CloudConfig:
    """Workspace crop and sampling of the grasp-stage point cloud.

    Defaults are the authors' operating point (grasper.py, Contact-GraspNet config).

    Attributes:
        n_points: number of points kept (``DATA.raw_num_points`` = 20 000 upstream).
        z_min_m: keep points with ``z > z_min_m`` (strict).
        z_max_m: keep points with ``z < z_max_m`` (strict).
        x_abs_max_m: keep points with ``|x| < x_abs_max_m`` (strict).
        y_abs_max_m: keep points with ``|y| < y_abs_max_m`` (strict).
        sampling: ``"inv_depth_mass"`` (p = softmax(1/z), without replacement) or ``"uniform"``
            (uniform without replacement).
        hand_max_depth_m: with a palm camera that sees the hand carrying it, the parts of the depth map
            nearer than this that reach the image border are the hand and are left out
            (:func:`hand_mask`); 0 = no such test (the authors' crop). 0.10 m clears the fingers and
            palm edge of the simulated hand in view (z-depths 0.015-0.09 m); the test also removes an
            object nearer than this where it reaches the border.
        hand_margin_px: the hand's pixels are grown by this many pixels (its silhouette's mixed depths).
        hand_max_fraction: a near region larger than this fraction of the image is not the hand (an
            object filling the view at the end of an approach).
    """

    n_points: int = 20_000
    z_min_m: float = 0.0
    z_max_m: float = 2.0
    x_abs_max_m: float = 0.5
    y_abs_max_m: float = 0.5
    sampling: str = "inv_depth_mass"
    hand_max_depth_m: float = 0.0
    hand_margin_px: int = 2
    hand_max_fraction: float = 0.25

    def __post_init__(self) -> None:
        check_int("cloud.n_points", self.n_points, min_value=1)
        check_positive("cloud.z_min_m", self.z_min_m, allow_zero=True)
        # the far and side bounds may be inf (no crop)
        if not (self.z_max_m > self.z_min_m):
            fail("cloud.z_max_m", f"> z_min_m={self.z_min_m} m", self.z_max_m)
        for name in ("x_abs_max_m", "y_abs_max_m"):
            if not (getattr(self, name) > 0):
                fail(f"cloud.{name}", "> 0 m", getattr(self, name))
        check_one_of("cloud.sampling", self.sampling, SAMPLING_MODES)
        check_positive("cloud.hand_max_depth_m", self.hand_max_depth_m, allow_zero=True)
        check_int("cloud.hand_margin_px", self.hand_margin_px, min_value=0)
        check_range("cloud.hand_max_fraction", self.hand_max_fraction, 0.0, 1.0, lo_open=True)


def hand_mask(
    depth: DepthMap, max_depth_m: float, margin_px: int = 0, max_fraction: float = 1.0
) -> NDArray[np.bool_]:
    """(H, W) bool: the pixels of the hand that carries a palm camera, found in the depth map.

    The hand is fixed to the camera and enters the view from a border, nearer than anything the hand
    reaches for: the pixels with valid depth in ``(0, max_depth_m)`` whose 8-connected region touches the
    image border and that cover at most ``max_fraction`` of the image, grown by ``margin_px`` (a square of
    side ``2 margin_px + 1``). A near region that does not reach the border (an object in front of the
    camera) or that is larger (an object filling the view) is kept.

    Args:
        depth: z-depth (H, W), metres, with its validity mask.
        max_depth_m: farthest depth of the hand, metres (> 0).
        margin_px: growth of the mask, pixels (>= 0).
        max_fraction: largest share of the image one region of the hand covers.

    Example:
        >>> from byogg.geometry.camera import Intrinsics
        >>> K = Intrinsics(fx=10.0, fy=10.0, cx=2.0, cy=2.0, width_px=5, height_px=5)
        >>> d = np.full((5, 5), 0.5, np.float32); d[4, 1:3] = 0.05; d[2, 2] = 0.05
        >>> hand_mask(DepthMap.from_raw(d, K), 0.1).astype(int)[2:]
        array([[0, 0, 0, 0, 0],
               [0, 0, 0, 0, 0],
               [0, 1, 1, 0, 0]])
    """
    d = depth.depth_m
    near = (depth.valid_mask & (d > 0) & (d < max_depth_m)).astype(np.uint8)
    if not near.any():
        return np.zeros(d.shape, bool)
    _, labels, stats, _ = cv2.connectedComponentsWithStats(near, connectivity=8)
    edge = np.concatenate([labels[0], labels[-1], labels[:, 0], labels[:, -1]])
    touching = np.unique(edge[edge > 0])
    touching = touching[stats[touching, cv2.CC_STAT_AREA] <= max_fraction * d.size]
    mask = np.isin(labels, touching) if touching.size else np.zeros(d.shape, bool)
    if margin_px > 0 and touching.size:
        side = 2 * margin_px + 1
        mask = cv2.dilate(mask.astype(np.uint8), np.ones((side, side), np.uint8)).astype(bool)
    return mask


def sample_pixels(
    depth_m: NDArray[np.floating], n: int, *, sampling: str, rng: np.random.Generator
) -> NDArray[np.int64]:
    """Choose ``min(n, len(depth_m))`` distinct indices into ``depth_m``.

    ``"inv_depth_mass"`` draws sequentially without replacement with probabilities
    ``softmax(1/z)``: each draw picks a remaining index with probability proportional to
    ``exp(1/z_i)``. It is implemented with the Gumbel-top-k trick (keys
    ``1/z_i - max(1/z) + Gumbel noise``, keep the ``n`` largest), which has exactly that
    distribution, works in log space (no overflow, the max subtraction is the usual
    stabilisation) and costs O(N). ``"uniform"`` is uniform without replacement.

    Args:
        depth_m: (N,) positive z-depths in metres.
        n: number of indices wanted.
        sampling: one of :data:`SAMPLING_MODES`.
        rng: random generator (the only source of randomness).

    Returns:
        (min(n, N),) int64 sorted, distinct indices.

    Raises:
        ConfigError: ``sampling`` is not one of :data:`SAMPLING_MODES`.
    """
    check_one_of("cloud.sampling", sampling, SAMPLING_MODES)
    count = int(depth_m.shape[0])
    if n >= count:
        return np.arange(count, dtype=np.int64)
    if sampling == "uniform":
        idx = rng.choice(count, size=n, replace=False)
    else:  # "inv_depth_mass"
        logits = 1.0 / np.asarray(depth_m, dtype=np.float64)
        keys = (logits - logits.max()) + rng.gumbel(size=count)
        idx = np.argpartition(keys, count - n)[count - n :]
    return np.sort(idx.astype(np.int64))


def depth_to_cloud(
    depth: DepthMap,
    image_rgb_u8: NDArray[np.uint8] | None = None,
    *,
    cfg: CloudConfig | None = None,
    rng: np.random.Generator,
    exclude_mask: NDArray[np.bool_] | None = None,
) -> PointCloud:
    """Unproject, crop and sample a depth map into the grasp-stage point cloud.

    If fewer valid cropped pixels than ``cfg.n_points`` exist, all of them are kept and the
    cloud is smaller than ``n_points``. Unlike the authors' code, the cloud is **not** padded
    with duplicated points: duplicates carry no information, but they bias every
    neighbourhood statistic downstream (kNN normals see repeated points, plane fits and
    point counts between the jaws count the same surface sample several times), so a grasp
    generator would score padded regions higher for no reason. Generators must accept any
    size (the ``antipodal`` generator does; Contact-GraspNet ports pad internally if they
    need a fixed size).

    Args:
        depth: metric depth D0 (z-depth, metres) with its validity mask and intrinsics.
        image_rgb_u8: optional (H, W, 3) uint8 RGB image of the same size; its pixels give
            the point colours.
        cfg: crop and sampling parameters (default :class:`CloudConfig`).
        rng: random generator used for the sampling (nothing else is random).
        exclude_mask: optional (H, W) bool, pixels never used (e.g. the hand's, known from calibration);
            with ``cfg.hand_max_depth_m`` > 0 the :func:`hand_mask` is left out as well.

    Returns:
        A :class:`~byogg.types.PointCloud` with ``points_cam_m`` (N, 3) float32 in the camera
        frame, ``pixels_uv`` (N, 2) int32 (column, row) of each point, and ``colors_u8``
        (N, 3) uint8 when an image is given. Points are in raster order of their pixels.

    Raises:
        ShapeError: if the image or ``exclude_mask`` does not match the depth map's size.

    Example:
        >>> from byogg.geometry.camera import Intrinsics
        >>> K = Intrinsics(fx=100.0, fy=100.0, cx=1.5, cy=1.5, width_px=4, height_px=4)
        >>> d = DepthMap.from_raw(np.full((4, 4), 0.5, np.float32), K)
        >>> cloud = depth_to_cloud(d, cfg=CloudConfig(n_points=5), rng=np.random.default_rng(0))
        >>> len(cloud), cloud.points_cam_m.dtype
        (5, dtype('float32'))
    """
    cfg = cfg if cfg is not None else CloudConfig()
    K = depth.intrinsics
    h, w = K.height_px, K.width_px
    if image_rgb_u8 is not None:
        img = np.asarray(image_rgb_u8)
        if img.shape != (h, w, 3) or img.dtype != np.uint8:
            raise ShapeError(
                f"image_rgb_u8: expected ({h}, {w}, 3) uint8 matching the depth map, got {img.shape} {img.dtype}",
                expected=(h, w, 3),
                actual=img.shape,
            )

    d = depth.depth_m
    mask = depth.valid_mask & (d > cfg.z_min_m) & (d < cfg.z_max_m)
    if exclude_mask is not None:
        ex = np.asarray(exclude_mask)
        if ex.shape != (h, w) or ex.dtype != np.bool_:
            raise ShapeError(
                f"exclude_mask: expected ({h}, {w}) bool matching the depth map, got {ex.shape} {ex.dtype}",
                expected=(h, w),
                actual=ex.shape,
            )
        mask &= ~ex
    if cfg.hand_max_depth_m > 0:
        mask &= ~hand_mask(depth, cfg.hand_max_depth_m, cfg.hand_margin_px, cfg.hand_max_fraction)
    v, u = np.nonzero(mask)
    z = d[v, u].astype(np.float64)
    x = (u - K.cx) * (z / K.fx)
    y = (v - K.cy) * (z / K.fy)
    keep = (np.abs(x) < cfg.x_abs_max_m) & (np.abs(y) < cfg.y_abs_max_m)
    u, v, x, y, z = u[keep], v[keep], x[keep], y[keep], z[keep]

    if z.shape[0] < cfg.n_points:
        log.debug(
            "depth_to_cloud: %d valid points in the workspace (< %d requested); keeping all",
            z.shape[0],
            cfg.n_points,
        )
    idx = sample_pixels(z, cfg.n_points, sampling=cfg.sampling, rng=rng)

    points = np.stack([x[idx], y[idx], z[idx]], axis=1).astype(np.float32)
    pixels = np.stack([u[idx], v[idx]], axis=1).astype(np.int32)
    colors = (
        None
        if image_rgb_u8 is None
        else np.ascontiguousarray(np.asarray(image_rgb_u8)[pixels[:, 1], pixels[:, 0]])
    )
    return PointCloud(points_cam_m=points, colors_u8=colors, pixels_uv=pixels)
