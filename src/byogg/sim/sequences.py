"""Synthetic eye-in-hand approach sequences with ground truth (the sequence contract, docs/design.md).

One sequence folder::

    SEQ/
      rgb/000000.png ...        8-bit RGB frames
      depth/000000.png ...      uint16 z-depth in mm (0 = no surface or farther than max_depth_m)
      intrinsics.txt            fx fy cx cy / width height
      poses.txt                 TUM, T_world_cam, world = camera frame of frame 0 (pose 0 = identity)
      meta.json                 fps, n_frames, generator, seed, target, camera, drawn parameters
                                (``camera_effects``: the drawn camera, when the effects are on)
      truth/                    ground truth the pipeline does not read
        seg/000000.png ...      uint16 object ids: 0 = background (table, walls, floor), 1..N = objects
                                (1 = the target), as listed in objects.json
        objects.json            ids, names, categories, splits, dimensions, T_world_obj, the target,
                                the intended grasp (aim point, contact point, approach, standoff), the table
        trajectory.json         per frame: camera-to-contact and camera-to-aim distances, wrist roll, hold flag
        camera.json             with camera effects: per frame the sub-frames rendered, the image motion
                                during the exposure (px), the auto-exposure gain and the white-balance gains

Every position and pose in these files is in the world frame of the run: the OpenCV camera
frame of frame 0 (x right, y down, z forward), metres. Sequences are deterministic for a
seed: the same ``(seed, index)`` gives byte-identical files, for a given version of the
generator. The reach planner's checks (:mod:`byogg.sim.approach`; version in meta.json
``approach.planner_version``) decide which draws are kept: a planner version that rejects a
draw an earlier version kept makes a different sequence for that seed. meta.json ``planning``
counts the scenes and reaches drawn for the sequence and why reaches were rejected (by the
planner or by the rendered-view checks).

:func:`generate_sequences` makes many in parallel (local processes or a Ray cluster,
:mod:`byogg.parallel`; a progress bar) and skips sequences that already exist, so an interrupted
run resumes where it stopped.
Writers are atomic (``SequenceWriter``): a folder either is complete or does not exist.

Options of the world, each off by default (a sequence made with them off is byte-identical to one made
without them, and meta.json names them only when on; each draws from its own stream of the sequence's
seed, so the scene and the reach are the same with and without them):

* ``camera_effects`` (:mod:`byogg.sim.camera_effects`): motion blur, rolling shutter, vignetting, noise,
  auto-exposure, white balance, gamma, JPEG in rgb/; depth/ and truth/ stay the clean render.
* ``surfaces`` (:mod:`byogg.sim.surfaces`): plain, glossy and repetitive tables and objects.
* ``hand`` (:mod:`byogg.sim.hand_in_view`): fingers and a palm edge in view, in rgb/ and depth/
  (truth/seg id 65535).
"""

from __future__ import annotations

import json
import logging
import os
import re
from collections.abc import Sequence as Seq
from concurrent.futures import ThreadPoolExecutor
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import Any

import cv2
import numpy as np
from numpy.typing import NDArray

from byogg.errors import ConfigError
from byogg.geometry.camera import D435_640x480, HANNES_640x480, Intrinsics
from byogg.geometry.se3 import inverse, make_T
from byogg.io.calibration import read_intrinsics
from byogg.io.sequence import SequenceWriter
from byogg.parallel import ExecutorConfig, Unit, marker_exists, run_units
from byogg.sim.approach import ApproachConfig, ApproachPlan, PlanStats, plan_approach
from byogg.sim.camera_effects import CameraEffectsConfig, CameraSimulator
from byogg.sim.hand_in_view import HAND_LABEL, HandInView, HandInViewConfig
from byogg.sim.objects import PAPER_OBJECTS
from byogg.sim.render import SceneRenderer
from byogg.sim.scene import GROUP_TARGET, Scene, SceneConfig, build_scene
from byogg.sim.surfaces import SurfaceConfig, Surfacer
from byogg.validate import check_int, check_one_of, check_positive, check_range, check_unit_interval, fail

os.environ.setdefault("MUJOCO_GL", "egl")

__all__ = ["SequenceConfig", "resolve_intrinsics", "generate_sequence", "generate_sequences", "sequence_name"]

log = logging.getLogger(__name__)

F64 = NDArray[np.float64]

BACKGROUND_ID = 0

# streams of a sequence's seed for the world's options (numpy SeedSequence spawn keys)
STREAM_CAMERA, STREAM_CAMERA_NOISE, _STREAM_SURFACES, _STREAM_HAND = 1, 2, 3, 4
_OPTIONS = ("camera_effects", "surfaces", "hand")  # SequenceConfig fields left out of meta.json while None


def resolve_intrinsics(camera: str | Path, width_px: int | None = None, height_px: int | None = None) -> Intrinsics:
    """Camera intrinsics from a name (``"hannes"``, ``"d435"``) or an intrinsics file (``fx fy cx cy`` [+ ``w h``]).

    Args:
        camera: ``"hannes"`` (the Hannes palm camera, 640x480), ``"d435"`` (RealSense D435 colour, 640x480), or
            a path to an intrinsics file in the authors' format.
        width_px: image width to scale to (with ``height_px``); None keeps the camera's own size.
        height_px: image height to scale to.

    Raises:
        ConfigError: unknown name or only one of width/height given.
        CalibrationError: a bad intrinsics file.
    """
    if (width_px is None) != (height_px is None):
        fail("width_px/height_px", "both or neither", (width_px, height_px))
    name = str(camera)
    if name.lower() == "hannes":
        K = HANNES_640x480
    elif name.lower() == "d435":
        K = D435_640x480
    elif Path(name).is_file():
        size = (width_px, height_px) if width_px is not None else None
        K = read_intrinsics(name, size_wh=size)
    else:
        raise ConfigError(f"camera: expected 'hannes', 'd435' or an intrinsics file, got {name!r}")
    if width_px is not None and (width_px, height_px) != K.size_wh:
        K = K.scaled(int(width_px), int(height_px))
    return K


@dataclass(frozen=True)
class SequenceConfig:
    """What a synthetic approach sequence looks like.

    Attributes:
        camera: ``"hannes"``, ``"d435"`` or an intrinsics file (see :func:`resolve_intrinsics`).
        width_px: image width (None: the camera's own, 640).
        height_px: image height (None: the camera's own, 480).
        scene: the tabletop (by default the target is one of the paper's five objects, standing upright;
            distractors from the whole catalogue, in any rest pose).
        approach: the simulated user.
        max_depth_m: depth farther than this is written as 0.
        min_target_visible: least fraction of the target's silhouette visible in frame 0 (occlusion limit).
        min_target_area: least fraction of frame 0 covered by the target.
        max_centre_offset: largest distance of the target's centroid from the image centre in frame 0, as a
            fraction of the image size.
        max_tries: scenes tried (each with several reaches) before giving up.
        image_format: ``"png"`` or ``"jpg"`` for rgb/.
        camera_effects: the camera's effects on rgb/ (None: the sharp render), drawn per sequence.
        surfaces: surface kinds of the table and objects (None: the scene's textures), drawn per sequence.
        hand: parts of the hand in view (None: no hand), drawn per sequence.
    """

    camera: str = "hannes"
    width_px: int | None = None
    height_px: int | None = None
    scene: SceneConfig = field(default_factory=lambda: SceneConfig(targets=PAPER_OBJECTS, target_upright=True))
    approach: ApproachConfig = field(default_factory=ApproachConfig)
    max_depth_m: float = 3.0
    min_target_visible: float = 0.6
    min_target_area: float = 0.004
    max_centre_offset: float = 0.25
    max_tries: int = 6
    image_format: str = "png"
    camera_effects: CameraEffectsConfig | None = None
    surfaces: SurfaceConfig | None = None
    hand: HandInViewConfig | None = None

    def __post_init__(self) -> None:
        if (self.width_px is None) != (self.height_px is None):
            fail("width_px/height_px", "both or neither", (self.width_px, self.height_px))
        if self.width_px is not None:
            check_int("width_px", self.width_px, min_value=16)
            check_int("height_px", self.height_px, min_value=16)
        check_positive("max_depth_m", self.max_depth_m)
        check_unit_interval("min_target_visible", self.min_target_visible)
        check_range("min_target_area", self.min_target_area, 0.0, 1.0, hi_open=True)
        check_range("max_centre_offset", self.max_centre_offset, 0.0, 1.0, lo_open=True)
        check_int("max_tries", self.max_tries, min_value=1)
        check_one_of("image_format", self.image_format, ("png", "jpg"))
        for name, kind in (("camera_effects", CameraEffectsConfig), ("surfaces", SurfaceConfig),
                           ("hand", HandInViewConfig)):
            value = getattr(self, name)
            if value is not None and not isinstance(value, kind):
                fail(name, f"None or a {kind.__name__}", value)

    def intrinsics(self) -> Intrinsics:
        return resolve_intrinsics(self.camera, self.width_px, self.height_px)


def sequence_name(index: int) -> str:
    """Folder name of sequence ``index`` inside an output directory: ``seq_000042``."""
    return f"seq_{index:06d}"


def seed_sequence(seed: int | Seq[int]) -> np.random.SeedSequence:
    ent = [int(seed)] if np.isscalar(seed) else [int(s) for s in seed]
    return np.random.SeedSequence(ent)


def seed_stream(seed_seq: np.random.SeedSequence, key: int) -> np.random.SeedSequence:
    """An independent stream of the sequence's seed (the scene's own generator never sees it)."""
    return np.random.SeedSequence(seed_seq.entropy, spawn_key=(*seed_seq.spawn_key, key))


def _check_views(r, plan, cfg: SequenceConfig, K: Intrinsics) -> tuple[bool, str, Any]:
    """Frame-0 and last-frame checks -> (ok, reason, frame-0 render)."""
    o0 = r.render(plan.T_mj_cam[0])
    tgt = o0.labels == 1
    n_vis = int(tgt.sum())
    if n_vis < cfg.min_target_area * tgt.size:
        return False, f"target too small in frame 0 ({n_vis} px)", None
    alone = r.render(plan.T_mj_cam[0], rgb=False, depth=False, labels=True, groups=(GROUP_TARGET,))
    n_all = int((alone.labels == 1).sum())
    if n_vis < cfg.min_target_visible * max(n_all, 1):
        return False, f"target occluded in frame 0 ({n_vis}/{n_all} px visible)", None
    v, u = np.nonzero(tgt)
    off = max(abs(u.mean() - (K.width_px - 1) / 2) / K.width_px, abs(v.mean() - (K.height_px - 1) / 2) / K.height_px)
    if off > cfg.max_centre_offset:
        return False, f"target off-centre in frame 0 ({off:.2f})", None
    last = r.render(plan.T_mj_cam[-1], rgb=False, depth=True, labels=True)
    cy, cx = K.height_px // 2, K.width_px // 2
    win = (slice(cy - 1, cy + 2), slice(cx - 1, cx + 2))
    if not (last.labels[win] == 1).all():
        return False, "the last frame does not face the target", None
    z = float(np.median(last.depth_m[win]))
    if not 0.5 * plan.standoff_m <= z <= 1.5 * plan.standoff_m + 0.01:
        return False, f"last-frame depth {z * 1000:.1f} mm vs standoff {plan.standoff_m * 1000:.1f} mm", None
    return True, "", o0


def _objects_truth(scene, plan, T_w_mj: F64) -> dict:
    objs = []
    for o in scene.objects:
        T = T_w_mj @ o.T_mj_obj
        objs.append({
            "id": o.id, "name": o.name, "category": o.model.category, "split": o.model.split, "ycb": o.model.ycb,
            "dims_m": [float(x) for x in o.model.dims_m], "rest_pose": o.rest_pose, "is_target": o.id == 1,
            "T_world_obj": T.tolist(), "mass_kg": o.model.mass_kg,
        })
    R, t = T_w_mj[:3, :3], T_w_mj[:3, 3]
    T_table = make_T(t=[0.0, 0.0, scene.table_top_z_m])
    return {
        "frame": "world = OpenCV camera frame of frame 0 (x right, y down, z forward), metres",
        "object_frame": "origin at the centre of the object's bounding box, z up when upright (byogg.sim.objects)",
        "ids": {"0": "background (table, walls, floor, nothing)", "1": "target", "2..N": "other objects"},
        "objects": objs,
        "target_id": 1,
        "grasp": {
            "aim_point_m": (R @ plan.aim_mj + t).tolist(),
            "contact_point_m": (R @ plan.contact_mj + t).tolist(),
            "approach": (R @ plan.approach_mj).tolist(),
            "standoff_m": plan.standoff_m,
            "camera_end_m": (R @ (plan.contact_mj - plan.standoff_m * plan.approach_mj) + t).tolist(),
        },
        "table": {
            "T_world_table": (T_w_mj @ T_table).tolist(),
            "size_m": list(scene.table_size_m),
            "normal": (R @ np.array([0.0, 0.0, 1.0])).tolist(),
            "note": "table frame: origin at the centre of the table top, z up (the table-top plane is z = 0)",
        },
        "T_world_mujoco": T_w_mj.tolist(),
    }


def trajectory_truth(plan, T_world_cams: F64, T_w_mj: F64, fps: float) -> dict:
    R, t = T_w_mj[:3, :3], T_w_mj[:3, 3]
    contact = R @ plan.contact_mj + t
    aim = R @ plan.aim_mj + t
    pos = T_world_cams[:, :3, 3]
    n = len(pos)
    return {
        "fps": fps,
        "t_s": [i / fps for i in range(n)],
        "camera_to_contact_m": np.linalg.norm(pos - contact, axis=1).tolist(),
        "camera_to_aim_m": np.linalg.norm(pos - aim, axis=1).tolist(),
        "wrist_roll_rad": plan.roll_rad.tolist(),
        "hold": [i >= n - plan.n_hold for i in range(n)],
        "params": plan.params,
    }


def generate_sequence(cfg: SequenceConfig, seed: int | Seq[int], out_dir: str | Path) -> Path:
    """Render one approach sequence into ``out_dir`` (created atomically; replaced if it exists).

    Args:
        cfg: what to make.
        seed: an int or a sequence of ints (e.g. ``(seed, index)``); the same seed gives identical files.
        out_dir: the sequence folder to write.

    Returns:
        ``out_dir``.

    Raises:
        ConfigError: no valid scene/reach in ``cfg.max_tries`` scenes.
    """
    out_dir = Path(out_dir)
    seed_seq = seed_sequence(seed)
    rng = np.random.default_rng(seed_seq)
    K = cfg.intrinsics()
    reason = ""
    stats = PlanStats()  # every reach drawn for this sequence, over all scenes
    surf = None if cfg.surfaces is None else Surfacer(cfg.surfaces, np.random.default_rng(seed_stream(seed_seq, _STREAM_SURFACES)))
    hand = None if cfg.hand is None else HandInView(cfg.hand, np.random.default_rng(seed_stream(seed_seq, _STREAM_HAND)), K)
    for attempt in range(cfg.max_tries):
        scene = build_scene(cfg.scene, rng, intrinsics=K, size_wh=K.size_wh, surfaces=surf, hand=hand)
        with SceneRenderer(scene, K, max_depth_m=cfg.max_depth_m) as r:
            plan, reason = _plan_with_views(r, scene, cfg, K, rng, stats)
            if plan is None:
                log.debug("sequence %s: scene %d rejected (%s)", out_dir.name, attempt, reason)
                continue
            return _write_sequence(r, scene, plan, cfg, K, out_dir,
                                   {"seed": seed_meta(seed_seq), "planning": {"scenes": attempt + 1, **stats.as_dict()}},
                                   seed_seq=seed_seq, hand=hand)
    raise ConfigError(f"sequence {out_dir}: no valid scene and reach in {cfg.max_tries} scenes (last: {reason})")


def _plan_with_views(r: SceneRenderer, scene: Scene, cfg: SequenceConfig, K: Intrinsics, rng: np.random.Generator,
                     stats: PlanStats) -> tuple[ApproachPlan | None, str]:
    """Up to 4 reaches planned in ``scene`` until one passes the rendered-view checks -> ``(plan or None, reason)``."""
    reason = ""
    for _ in range(4):
        try:
            cand = plan_approach(scene, cfg.approach, rng, stats=stats)
        except ConfigError as exc:
            return None, str(exc)
        ok, reason, _ = _check_views(r, cand, cfg, K)
        if ok:
            return cand, reason
        # a reach the planner accepted but the rendered views reject counts as rejected too
        stats.accepted -= 1
        stats.reject("views: " + _reason_key(reason))
    return None, reason


def seed_meta(seed_seq: np.random.SeedSequence) -> int | list[int]:
    """The seed as written in meta.json: an int, or the list of ints of a ``(seed, index)`` seed."""
    return [int(x) for x in seed_seq.entropy] if not np.isscalar(seed_seq.entropy) else int(seed_seq.entropy)


def _write_sequence(r: SceneRenderer, scene: Scene, plan: ApproachPlan, cfg: SequenceConfig, K: Intrinsics,
                    out_dir: Path, meta_run: dict[str, Any], *, seed_seq: np.random.SeedSequence,
                    hand: HandInView | None = None) -> Path:
    """Render every frame of ``plan`` and write the sequence folder (atomically) -> ``out_dir``.

    ``meta_run`` holds meta.json's ``seed`` and ``planning`` entries; ``seed_seq`` seeds the camera effects.
    """
    T_w_mj = inverse(plan.T_mj_cam[0])
    T_world_cams = np.einsum("ij,njk->nik", T_w_mj, plan.T_mj_cam)
    T_world_cams[0] = np.eye(4)
    writer = SequenceWriter(out_dir, K, fps=cfg.approach.fps, image_format=cfg.image_format)
    seg_dir = writer.extra_dir / "truth" / "seg"
    seg_dir.mkdir(parents=True)
    hand_on = hand is not None and bool(hand.geom_ids)

    def render(T: F64, **kw: Any):  # the renderer with the hand in front of the camera
        if hand_on:
            hand.place(r.data, T)
        return r.render(T, **kw)

    cam = camera_simulator(cfg.camera_effects, K, plan.T_mj_cam, cfg.approach.fps, seed_seq)
    try:
        # encode files on a helper thread while the next frame renders (OpenCV releases the GIL)
        with ThreadPoolExecutor(max_workers=1) as pool:
            futures = []
            for k, T in enumerate(plan.T_mj_cam):
                o = render(T)
                rgb = o.rgb
                if cam is not None:  # the hand moves with the camera: its pixels do not size the blur's sub-frames
                    world = np.where(o.labels == HAND_LABEL, 0.0, o.depth_m) if hand_on else o.depth_m
                    rgb = cam.frame(k, lambda T_sub: render(T_sub, depth=False, labels=False).rgb, depth_m=world,
                                    sharp_rgb=o.rgb)
                futures.append(pool.submit(write_frame, writer, seg_dir, k, rgb, o.depth_m,
                                           o.labels.astype(np.uint16), T_world_cams[k]))
            for f in futures:
                f.result()
        truth = writer.extra_dir / "truth"
        objects = _objects_truth(scene, plan, T_w_mj)
        if hand_on:
            objects["ids"][str(HAND_LABEL)] = "the hand in view (meta.json scene.hand)"
        (truth / "objects.json").write_text(json.dumps(objects, indent=1))
        (truth / "trajectory.json").write_text(
            json.dumps(trajectory_truth(plan, T_world_cams, T_w_mj, cfg.approach.fps), indent=1, default=json_default))
        meta = sequence_meta({"generator": "byogg.sim.sequences"}, scene, plan, cfg, meta_run, describe(cfg))
        return finish_sequence(writer, meta, cam, cfg.camera_effects)
    except BaseException:
        writer.abort()
        raise


def camera_simulator(effects: CameraEffectsConfig | None, K: Intrinsics, T_cams: F64, fps: float,
                     seed_seq: np.random.SeedSequence) -> CameraSimulator | None:
    """The sequence's camera (its parameters drawn from ``effects`` on the seed's own streams), or None when off.

    ``T_cams`` (N, 4, 4) are the frames' camera poses in the renderer's world (any renderer).
    """
    if effects is None:
        return None
    params = effects.draw(np.random.default_rng(seed_stream(seed_seq, STREAM_CAMERA)))
    return CameraSimulator(params, K, T_cams, fps, seed_stream(seed_seq, STREAM_CAMERA_NOISE))


def sequence_meta(head: dict[str, Any], scene: Any, plan: ApproachPlan, cfg: Any, meta_run: dict[str, Any],
                  config: dict[str, Any]) -> dict[str, Any]:
    """meta.json of a sequence: ``head`` (generator, renderer) then what every world writes.

    ``scene`` has ``target``, ``objects`` and ``info`` (a MuJoCo or pybullet scene); ``cfg`` has ``camera`` and
    ``max_depth_m``; ``meta_run`` holds ``seed`` and ``planning``; ``config`` is the config as plain data.
    """
    return {
        **head,
        "seed": meta_run["seed"],
        "camera": str(cfg.camera),
        "target": scene.target.name,
        "target_split": scene.target.model.split,
        "objects": [o.name for o in scene.objects],
        "scene": scene.info,
        "approach": plan.params,
        "planning": meta_run["planning"],
        "max_depth_m": cfg.max_depth_m,
        "ground_truth": "truth/ (seg, objects.json, trajectory.json); poses.txt",
        "config": config,
    }


def finish_sequence(writer: SequenceWriter, meta: dict[str, Any], cam: CameraSimulator | None,
                    effects: CameraEffectsConfig | None) -> Path:
    """Write truth/camera.json and meta.json's ``camera_effects`` when the camera has effects, then finish ``writer``."""
    if cam is not None:
        (writer.extra_dir / "truth" / "camera.json").write_text(json.dumps({
            "note": "per frame: renders averaged (subframes), image motion during the exposure (motion_px, "
                    "95th percentile of the frame's surfaces), auto-exposure gain, (r, g, b) white-balance gains, "
                    "metered linear mean",
            "frames": cam.records}, indent=1, default=json_default))
        meta = {**meta, "camera_effects": {"preset": effects.preset, **cam.params.as_dict()}}
    return writer.finish(meta=json.loads(json.dumps(meta, default=json_default)))


def _reason_key(message: str) -> str:
    """A rejection message without its numbers (``"target occluded in frame 0 (12/80 px visible)"`` -> the part before
    the bracket), for counting rejections by kind."""
    return re.sub(r"\s+", " ", re.sub(r"-?\d+(\.\d+)?", "N", message.split(" (")[0])).strip()


def write_frame(writer: SequenceWriter, seg_dir: Path, k: int, rgb, depth_m, seg_u16, T_world_cam) -> None:
    writer.add(rgb, depth_m=depth_m, T_world_cam=T_world_cam)
    if not cv2.imwrite(str(seg_dir / f"{k:06d}.png"), seg_u16):
        raise OSError(f"{seg_dir}: could not write segmentation frame {k}")


def json_default(o: Any) -> Any:
    if isinstance(o, np.ndarray):
        return o.tolist()
    if isinstance(o, (np.floating, np.integer, np.bool_)):
        return o.item()
    raise TypeError(f"not JSON serialisable: {type(o).__name__}")


# ----------------------------------------------------------------------------------------------------------
# many sequences, in parallel, resumable
# ----------------------------------------------------------------------------------------------------------


def _sequence_unit(args: tuple, root: Path) -> int:
    """A unit of :func:`make_sequences`: ``task((cfg, seed, index, root))`` writes ``root/seq_<index>``."""
    task, cfg, seed, index = args
    return task((cfg, seed, index, str(root)))


def _sequence_task(args: tuple) -> int:
    cfg, seed, index, out = args
    generate_sequence(cfg, (seed, index), Path(out) / sequence_name(index))
    return 1


def generate_sequences(n: int, seed: int, out: str | Path, cfg: SequenceConfig | None = None, *, workers: int = 2,
                       progress: bool = True, start_index: int = 0,
                       executor: ExecutorConfig | None = None) -> list[Path]:
    """Make sequences ``start_index .. start_index + n - 1`` under ``out`` (``out/seq_000000`` ...).

    Sequence ``i`` uses the seed ``(seed, i)``, so results do not depend on ``n``, the executor, the number
    of workers or the order in which workers finish. Existing sequence folders are skipped (resume). Local
    workers are *spawned* processes (each makes its own EGL context), so a script calling this with
    ``workers > 1`` needs the usual ``if __name__ == "__main__":`` guard.

    Args:
        n: number of sequences.
        seed: base seed.
        out: output directory (created).
        cfg: what to make (default :class:`SequenceConfig`).
        workers: processes (1 = in this process); used when ``executor`` is None.
        progress: show a tqdm progress bar.
        start_index: index of the first sequence.
        executor: local processes or a Ray cluster (:class:`byogg.parallel.ExecutorConfig`; default: local
            with ``workers``).

    Returns:
        The sequence folders, in index order (existing ones included).
    """
    return make_sequences(_sequence_task, cfg or SequenceConfig(), n, seed, out, workers=workers, progress=progress,
                          start_index=start_index, desc="sequences", executor=executor)


def make_sequences(task, cfg: Any, n: int, seed: int, out: str | Path, *, workers: int, progress: bool,
                   start_index: int, desc: str, executor: ExecutorConfig | None = None) -> list[Path]:
    """Sequences ``start_index ..`` of any world: ``task((cfg, seed, index, out))`` (a module-level function, so
    workers can import it) writes ``out/seq_<index>`` with the seed ``(seed, index)``; existing ones are
    skipped. ``executor`` (default: local with ``workers``) runs one unit per sequence. Returns the folders
    in index order."""
    check_int("n", n, min_value=0)
    check_int("workers", workers, min_value=1)
    executor = executor or ExecutorConfig(workers=workers)
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    idx = list(range(start_index, start_index + n))
    units = [Unit(key=f"sequence {i}", fn=_sequence_unit, args=(task, cfg, int(seed), i), marker=sequence_name(i))
             for i in idx]
    todo = [u for u in units if not marker_exists(out, u)]
    if len(todo) < len(idx):
        log.info("%s: %d of %d exist, skipping them", desc, len(idx) - len(todo), len(idx))
    run_units(todo, out, executor, progress=progress, desc=desc, unit="seq", total=n, initial=n - len(todo))
    return [out / sequence_name(i) for i in idx]


def config_with(cfg: SequenceConfig, **changes: Any) -> SequenceConfig:
    """A copy of ``cfg`` with top-level or ``scene.*`` / ``approach.*`` fields changed (``scene__targets=...``)."""
    top, sc, ap = {}, {}, {}
    for k, v in changes.items():
        if k.startswith("scene__"):
            sc[k[7:]] = v
        elif k.startswith("approach__"):
            ap[k[10:]] = v
        else:
            top[k] = v
    if sc:
        top["scene"] = replace(cfg.scene, **sc)
    if ap:
        top["approach"] = replace(cfg.approach, **ap)
    return replace(cfg, **top)


def describe(cfg: SequenceConfig) -> dict:
    """The config as plain data (for meta files and logs); the world's options only when they are on."""
    d = json.loads(json.dumps(asdict(cfg), default=json_default))
    for name in _OPTIONS:
        if d.get(name) is None:
            d.pop(name, None)
    return d
