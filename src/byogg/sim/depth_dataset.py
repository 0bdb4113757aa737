"""The SynV2 depth dataset: RGB + metric depth pairs of random cluttered tabletops.

SynV2 (the paper, §IV): clutter and occlusions from a random number of objects, a random
camera optical-axis direction (objects are not always centred), random light direction and
intensity; here also new procedural textures per scene and material jitter per view.

Layout of a dataset folder::

    OUT/
      rgb/000000.png ...      8-bit RGB
      depth/000000.png ...    uint16 z-depth in mm, 0 = no surface or farther than max_depth_m
      intrinsics.txt          fx fy cx cy / width height (all images share the camera)
      scenes/000000.json ...  per scene: its images, objects (names, categories, splits) and camera poses
      meta.json               generator, seed, split, object names, config, number of images

Image ``i`` belongs to scene ``i // views_per_scene``; scene ``s`` is drawn from the seed
``(seed, s)``, so a dataset is deterministic for a seed whatever the number of workers, and
an interrupted run resumes: a scene whose ``scenes/<s>.json`` and images exist is skipped
(``scenes/<s>.json`` is written last, every file is written atomically).

Splits: ``known`` uses only the known objects (training data, as in the paper), ``unknown``
only the unknown ones (a test set of unseen objects), ``all`` both
(see :mod:`byogg.sim.objects`).
"""

from __future__ import annotations

import json
import logging
import math
import os
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from byogg.errors import ConfigError
from byogg.geometry.camera import Intrinsics
from byogg.geometry.se3 import make_T, so3_exp
from byogg.io.atomic import write_text_atomic
from byogg.io.calibration import write_intrinsics
from byogg.io.images import write_depth_png, write_rgb
from byogg.parallel import ExecutorConfig, Unit, run_units
from byogg.sim.approach import look_rotation
from byogg.sim.objects import object_names
from byogg.sim.render import SceneRenderer
from byogg.sim.scene import SceneConfig, build_scene
from byogg.sim.scene_randomise import randomise_lights, randomise_materials
from byogg.sim.sequences import resolve_intrinsics
from byogg.sim.surfaces import SurfaceConfig, Surfacer
from byogg.validate import (
    check_int,
    check_one_of,
    check_pair,
    check_positive,
    check_range,
    check_unit_interval,
    fail,
)

os.environ.setdefault("MUJOCO_GL", "egl")

__all__ = [
    "DepthDatasetConfig",
    "DATASET_SPLITS",
    "VIEW_PRESETS",
    "sample_view",
    "generate_depth_dataset",
    "render_scene_views",
]

log = logging.getLogger(__name__)

F64 = NDArray[np.float64]

DATASET_SPLITS = ("known", "unknown", "all", "known+procedural")


#: The stream of a scene's surface draws: ``SeedSequence([seed, SURFACE_SEED_KEY, scene])``.
SURFACE_SEED_KEY = 1000033


@dataclass(frozen=True)
class DepthDatasetConfig:
    """What the SynV2-style depth dataset looks like.

    Attributes:
        camera: ``"hannes"``, ``"d435"`` or an intrinsics file.
        width_px: image width (None: the camera's own).
        height_px: image height (None: the camera's own).
        split: objects drawn from ``"known"``, ``"unknown"``, ``"all"`` or ``"known+procedural"`` (the known
            objects and the random training shapes of :func:`byogg.sim.objects.object_names`).
        scene: the tabletops (its ``split``/``objects`` are overridden by ``split``).
        views_per_scene: images rendered per scene (new camera, lights and material jitter each).
        distance_m: range of the camera distance to its look-at point.
        elevation_deg: range of the downward look angle.
        axis_jitter_deg: largest angle between the optical axis and the direction to the look-at point.
        roll_deg: largest roll about the optical axis (either sign).
        p_look_at_object: probability that the look-at point is an object (else a point on the table).
        max_depth_m: depth farther than this is written as 0.
        min_valid_fraction: least fraction of pixels with a valid depth for a view to be kept.
        max_view_tries: camera draws per view before giving up on the scene.
        image_format: ``"png"`` or ``"jpg"``.
        surfaces: surface kinds of the table and objects (:mod:`byogg.sim.surfaces`; None: the scene's
            textures), drawn per scene from ``(seed, SURFACE_SEED_KEY, scene)``.
    """

    camera: str = "hannes"
    width_px: int | None = None
    height_px: int | None = None
    split: str = "known"
    scene: SceneConfig = field(default_factory=lambda: SceneConfig(n_objects_min=1, n_objects_max=10))
    views_per_scene: int = 4
    distance_m: tuple[float, float] = (0.15, 0.9)
    elevation_deg: tuple[float, float] = (10.0, 80.0)
    axis_jitter_deg: float = 20.0
    roll_deg: float = 90.0
    p_look_at_object: float = 0.7
    max_depth_m: float = 3.0
    min_valid_fraction: float = 0.5
    max_view_tries: int = 40
    image_format: str = "png"
    surfaces: SurfaceConfig | None = None

    def __post_init__(self) -> None:
        check_one_of("split", self.split, DATASET_SPLITS)
        if (self.width_px is None) != (self.height_px is None):
            fail("width_px/height_px", "both or neither", (self.width_px, self.height_px))
        check_int("views_per_scene", self.views_per_scene, min_value=1)
        check_pair("distance_m", self.distance_m)
        check_range("distance_m[0]", self.distance_m[0], 0.02, lo_open=True, unit="m")
        check_pair("elevation_deg", self.elevation_deg, lo=-5.0)
        check_range("elevation_deg[1]", self.elevation_deg[1], hi=88.0, hi_open=True, unit="deg")
        check_unit_interval("p_look_at_object", self.p_look_at_object)
        check_unit_interval("min_valid_fraction", self.min_valid_fraction)
        check_positive("max_depth_m", self.max_depth_m)
        check_int("max_view_tries", self.max_view_tries, min_value=1)
        check_one_of("image_format", self.image_format, ("png", "jpg"))

    def intrinsics(self) -> Intrinsics:
        return resolve_intrinsics(self.camera, self.width_px, self.height_px)

    def scene_config(self) -> SceneConfig:
        return replace(self.scene, split=self.split, objects=(), targets=())


#: Camera view distributions (fields of :class:`DepthDatasetConfig`).
#:
#: * ``synv2``: the paper's SynV2 spirit, any view of the tabletop: 0.15-0.9 m, looking 10-80 deg down,
#:   any roll up to 90 deg, 30 % of views at a bare table point.
#: * ``handcam``: the views the depth model serves in byogg, the palm camera at the start of a reach
#:   (frame F0, where depth is estimated): the user points the hand at an object from 0.25-0.85 m,
#:   5-60 deg down, with a wrist roll up to 30 deg. It covers the start poses of
#:   :class:`byogg.sim.approach.ApproachConfig` (0.35-0.7 m, 15-45 deg, roll 12 deg) with margin.
VIEW_PRESETS: dict[str, dict[str, Any]] = {
    "synv2": {
        "distance_m": (0.15, 0.9),
        "elevation_deg": (10.0, 80.0),
        "axis_jitter_deg": 20.0,
        "roll_deg": 90.0,
        "p_look_at_object": 0.7,
    },
    "handcam": {
        "distance_m": (0.25, 0.85),
        "elevation_deg": (5.0, 60.0),
        "axis_jitter_deg": 12.0,
        "roll_deg": 30.0,
        "p_look_at_object": 0.9,
    },
}


def _random_rotation_small(rng: np.random.Generator, max_deg: float) -> F64:
    axis = rng.normal(size=3)
    axis /= np.linalg.norm(axis)
    ang = np.deg2rad(max_deg) * np.sqrt(rng.uniform(0, 1))  # uniform over the cap's area
    return so3_exp(axis * ang)


def _inside_any(scene, p: F64, margin: float) -> bool:
    for o in scene.objects:
        T = o.T_mj_obj
        q = T[:3, :3].T @ (p - T[:3, 3])
        if np.all(np.abs(q) <= o.model.dims_m / 2 + margin):
            return True
    return False


def sample_view(scene, cfg: DepthDatasetConfig, rng: np.random.Generator) -> F64:
    """A SynV2 camera pose ``T_mj_cam`` (4, 4, OpenCV camera) above the scene's table.

    The camera looks at an object or a table point from a random direction and distance; the
    optical axis is then tilted by up to ``axis_jitter_deg`` and rolled by up to ``roll_deg``.
    """
    top = scene.table_top_z_m
    room = scene.info["room"]
    for _ in range(200):
        if rng.random() < cfg.p_look_at_object:
            o = scene.objects[int(rng.integers(len(scene.objects)))]
            look = o.T_mj_obj[:3, 3] + rng.normal(0, 0.01, 3)
        else:
            c = scene.target.T_mj_obj[:3, 3]
            look = np.array([c[0] + rng.uniform(-0.3, 0.3), c[1] + rng.uniform(-0.3, 0.3), top])
        az = rng.uniform(-np.pi, np.pi)
        el = np.deg2rad(rng.uniform(*cfg.elevation_deg))
        d = rng.uniform(*cfg.distance_m)
        v = np.array([np.cos(el) * np.cos(az), np.cos(el) * np.sin(az), -np.sin(el)])
        pos = look - d * v
        if pos[2] < top + 0.02 or pos[2] > 2.2:
            continue
        if abs(pos[0]) > room["side_m"] - 0.1 or not -room["front_m"] + 0.1 < pos[1] < room["back_m"] - 0.1:
            continue
        if _inside_any(scene, pos, 0.02):
            continue
        R = look_rotation(v, roll_rad=np.deg2rad(rng.uniform(-cfg.roll_deg, cfg.roll_deg)))
        R = _random_rotation_small(rng, cfg.axis_jitter_deg) @ R
        return make_T(R, pos)
    raise ConfigError("depth dataset: no camera pose found for a scene (room too small?)")


def render_scene_views(cfg: DepthDatasetConfig, seed: int, scene_index: int, n_views: int):
    """Build scene ``scene_index`` of a dataset and render ``n_views`` SynV2 views.

    Yields:
        ``(view index, rgb (H, W, 3) uint8, depth_m (H, W) float32, T_mj_cam (4, 4))``; the scene object comes
        first as ``(-1, scene, None, None)``.
    """
    rng = np.random.default_rng(np.random.SeedSequence([int(seed), int(scene_index)]))
    K = cfg.intrinsics()
    surf = None if cfg.surfaces is None else Surfacer(
        cfg.surfaces, np.random.default_rng(np.random.SeedSequence([int(seed), SURFACE_SEED_KEY, int(scene_index)])))
    scene = build_scene(cfg.scene_config(), rng, intrinsics=K, size_wh=K.size_wh, surfaces=surf)
    yield -1, scene, None, None
    with SceneRenderer(scene, K, max_depth_m=cfg.max_depth_m) as r:
        for v in range(n_views):
            randomise_lights(scene, rng)
            randomise_materials(scene, rng)
            for _ in range(cfg.max_view_tries):
                T = sample_view(scene, cfg, rng)
                o = r.render(T, labels=False)
                if (o.depth_m > 0).mean() >= cfg.min_valid_fraction and float(
                    o.depth_m[o.depth_m > 0].min()
                ) > 0.05:
                    break
            else:
                raise ConfigError(
                    f"depth dataset: scene {scene_index}: no valid view in {cfg.max_view_tries} tries"
                )
            yield v, o.rgb, o.depth_m, T


def _atomic_write(path: Path, writer, *args) -> None:
    """Write through ``<dataset>/.tmp/`` and rename, so a listed file is always complete."""
    tmp_dir = path.parent.parent / ".tmp"
    tmp_dir.mkdir(exist_ok=True)
    tmp = tmp_dir / f"{path.parent.name}_{path.name}"
    writer(tmp, *args)
    os.replace(tmp, path)


def _scene_unit(args: tuple, root: Path) -> int:
    """A unit of :func:`generate_depth_dataset`: scene ``s`` under ``root`` (marker ``scenes/<s>.json``)."""
    return _scene_task((*args, str(root)))


def _scene_task(args: tuple) -> int:
    cfg, seed, s, first, count, out = args
    out = Path(out)
    for sub in ("rgb", "depth", "scenes"):
        (out / sub).mkdir(parents=True, exist_ok=True)
    views = []
    scene = None
    for v, a, depth, T in render_scene_views(cfg, seed, s, count):
        if v < 0:
            scene = a
            continue
        i = first + v
        _atomic_write(out / "rgb" / f"{i:06d}.{cfg.image_format}", write_rgb, a)
        _atomic_write(out / "depth" / f"{i:06d}.png", write_depth_png, depth)
        T_table_cam = T.copy()
        T_table_cam[2, 3] -= scene.table_top_z_m
        views.append({"image": i, "T_table_cam": T_table_cam.tolist()})
    info = {
        "scene": s,
        "images": [first + v for v in range(count)],
        "objects": [
            {
                "id": o.id,
                "name": o.name,
                "category": o.model.category,
                "split": o.model.split,
                "T_table_obj": _table_pose(o.T_mj_obj, scene.table_top_z_m),
            }
            for o in scene.objects
        ],
        "views": views,
        "frame": "table frame: origin at the centre of the table top, z up; cameras are OpenCV frames",
        "textures": scene.info["textures"],
    }
    _atomic_write(out / "scenes" / f"{s:06d}.json", lambda p, d: p.write_text(json.dumps(d, indent=1)), info)
    return count


def _table_pose(T_mj: F64, top: float) -> list:
    T = np.array(T_mj, dtype=np.float64)
    T[2, 3] -= top
    return T.tolist()


def _scene_done(out: Path, s: int, first: int, count: int, ext: str) -> bool:
    if not (out / "scenes" / f"{s:06d}.json").is_file():
        return False
    return all(
        (out / "rgb" / f"{i:06d}.{ext}").is_file() and (out / "depth" / f"{i:06d}.png").is_file()
        for i in range(first, first + count)
    )


def generate_depth_dataset(
    n: int,
    seed: int,
    out: str | Path,
    cfg: DepthDatasetConfig | None = None,
    *,
    split: str | None = None,
    workers: int = 2,
    progress: bool = True,
    executor: ExecutorConfig | None = None,
) -> Path:
    """Make (or complete) a SynV2-style dataset of ``n`` RGB + depth pairs in ``out``.

    One unit per scene (:mod:`byogg.parallel`); the files do not depend on the executor or the workers.

    Args:
        n: number of images.
        seed: base seed (scene ``s`` uses ``(seed, s)``).
        out: dataset folder (created).
        cfg: the dataset (default :class:`DepthDatasetConfig`).
        split: overrides ``cfg.split`` (``"known"``, ``"unknown"``, ``"all"``).
        workers: processes (1 = in this process); used when ``executor`` is None.
        progress: show a tqdm progress bar (images).
        executor: local processes or a Ray cluster (default: local with ``workers``).

    Returns:
        ``out``.
    """
    check_int("n", n, min_value=0)
    check_int("workers", workers, min_value=1)
    executor = executor or ExecutorConfig(workers=workers)
    cfg = cfg or DepthDatasetConfig()
    if split is not None:
        cfg = replace(cfg, split=split)
    out = Path(out)
    for sub in ("rgb", "depth", "scenes"):
        (out / sub).mkdir(parents=True, exist_ok=True)
    V = cfg.views_per_scene
    n_scenes = math.ceil(n / V)
    units, done = [], 0
    for s in range(n_scenes):
        first, count = s * V, min(V, n - s * V)
        if _scene_done(out, s, first, count, cfg.image_format):
            done += count
        else:
            units.append(Unit(key=f"scene {s}", fn=_scene_unit, args=(cfg, int(seed), s, first, count),
                              marker=f"scenes/{s:06d}.json", size=count))
    K = cfg.intrinsics()
    write_intrinsics(out / "intrinsics.txt", K)
    run_units(units, out, executor, progress=progress, desc=f"depth dataset ({cfg.split})", unit="img",
              total=n, initial=done)
    meta = {
        "generator": "byogg.sim.depth_dataset",
        "seed": int(seed),
        "n_images": n,
        "split": cfg.split,
        "objects": list(object_names(cfg.split)),
        "views_per_scene": V,
        "views": view_preset_name(cfg),
        "depth": "uint16 PNG, z-depth in millimetres, 0 = no value",
        "config": describe(cfg),
    }
    write_text_atomic(out / "meta.json", json.dumps(meta, indent=1))  # a killed run leaves the old one or none
    tmp = out / ".tmp"
    if tmp.is_dir() and not any(tmp.iterdir()):
        tmp.rmdir()
    return out


def view_preset_name(cfg: DepthDatasetConfig) -> str:
    """The name of the :data:`VIEW_PRESETS` entry ``cfg`` uses, or ``"custom"``."""
    for name, fields in VIEW_PRESETS.items():
        if all(
            tuple(getattr(cfg, k)) == tuple(v) if isinstance(v, tuple) else getattr(cfg, k) == v
            for k, v in fields.items()
        ):
            return name
    return "custom"


def describe(cfg: DepthDatasetConfig) -> dict[str, Any]:
    """The config as plain data (for meta files and logs; ``surfaces`` only when set)."""
    out = json.loads(json.dumps(asdict(cfg), default=str))
    if cfg.surfaces is None:
        out.pop("surfaces")
    return out
