"""Approach sequences rendered by pybullet, in the sequence contract (the same files as :mod:`byogg.sim.sequences`).

One sequence folder (every position and pose in the world of the run: the OpenCV camera frame
of frame 0, x right, y down, z forward, metres)::

    SEQ/
      rgb/000000.png ...        8-bit RGB frames (TinyRenderer)
      depth/000000.png ...      uint16 z-depth in mm (0 = no surface or farther than max_depth_m)
      intrinsics.txt            fx fy cx cy / width height
      poses.txt                 TUM, T_world_cam, world = camera frame of frame 0 (pose 0 = identity)
      meta.json                 fps, n_frames, generator, renderer, seed, target, camera, drawn parameters
      truth/
        seg/000000.png ...      uint16 object ids: 0 = background (table, walls, floor), 1..N = objects (1 = target)
        objects.json            ids, names, categories, dimensions, T_world_obj, the target, the intended grasp
                                (aim point, contact point, approach, standoff), the table
        trajectory.json         per frame: camera-to-contact and camera-to-aim distances, wrist roll, hold flag
        camera.json             with camera effects: per frame the sub-frames rendered, the image motion during
                                the exposure (px), the auto-exposure and white-balance gains

The reach is planned by the project's reach planner (:func:`byogg.sim.approach.plan_approach`,
which casts its rays into the pybullet scene, :class:`~byogg.sim.pybullet_world.scene.BulletScene`),
except its occlusion check, which is MuJoCo's: here the same rule (a fraction of the target's
surface samples hidden behind other bodies, at ``occlusion_check_frames`` frames from frame 0 to
the last) is checked with pybullet's ray casts. Then rendered-view checks as in the MuJoCo
world: the target covers ``min_target_area`` of frame 0 near its centre, and the last frame's
centre sees the target at about the standoff. meta.json ``planning`` counts the draws and why
reaches were rejected.

With ``camera_effects`` (:mod:`byogg.sim.camera_effects`, the same camera as the MuJoCo world's,
drawn from its own streams of the sequence's seed, so the scene and the reach do not change),
rgb/ is what a real camera makes of the renders (sub-frames rendered along the trajectory for the
motion blur); depth/ and truth/ stay the clean render; meta.json ``camera_effects`` names the
drawn camera.

A ``(seed, index)`` gives byte-identical files on one machine and pybullet version.
"""

from __future__ import annotations

import json
import logging
from collections.abc import Sequence as Seq
from concurrent.futures import ThreadPoolExecutor
from dataclasses import asdict, replace
from importlib import metadata
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from byogg.errors import ConfigError
from byogg.geometry.camera import Intrinsics
from byogg.geometry.se3 import inverse, make_T
from byogg.io.sequence import SequenceWriter
from byogg.parallel import ExecutorConfig
from byogg.sim.approach import ApproachPlan, PlanStats, plan_approach, target_surface_samples
from byogg.sim.pybullet_world.config import BulletSequenceConfig
from byogg.sim.pybullet_world.scene import BulletScene
from byogg.sim.pybullet_world.world import build_world
from byogg.sim.sequences import (
    camera_simulator,
    finish_sequence,
    json_default,
    make_sequences,
    seed_meta,
    seed_sequence,
    sequence_meta,
    sequence_name,
    trajectory_truth,
    write_frame,
)

__all__ = ["GENERATOR", "generate_sequence", "generate_sequences", "describe"]

log = logging.getLogger(__name__)

F64 = NDArray[np.float64]

GENERATOR = "byogg.sim.pybullet_world"


def _occlusion(scene: BulletScene, plan: ApproachPlan, cfg: BulletSequenceConfig) -> float:
    """Largest fraction of the target's surface samples hidden behind other bodies over the checked frames."""
    ac = cfg.approach
    pos = plan.T_mj_cam[:, :3, 3]
    frames = np.unique(np.linspace(0, len(pos) - 1, ac.occlusion_check_frames).round().astype(int))
    samples = target_surface_samples(scene.target, ac.occlusion_samples)
    return float(scene.target_occlusion(pos[frames], samples).max())


def _check_views(scene: BulletScene, plan: ApproachPlan, cfg: BulletSequenceConfig, K: Intrinsics) -> str:
    """Frame-0 and last-frame checks on renders -> the rejection reason, or "" when both pass."""
    o0 = scene.render(plan.T_mj_cam[0])
    tgt = o0.labels == 1
    n_vis = int(tgt.sum())
    if n_vis < cfg.min_target_area * tgt.size:
        return f"target too small in frame 0 ({n_vis} px)"
    v, u = np.nonzero(tgt)
    off = max(abs(u.mean() - (K.width_px - 1) / 2) / K.width_px, abs(v.mean() - (K.height_px - 1) / 2) / K.height_px)
    if off > cfg.max_centre_offset:
        return f"target off-centre in frame 0 ({off:.2f})"
    last = scene.render(plan.T_mj_cam[-1])
    cy, cx = K.height_px // 2, K.width_px // 2
    win = (slice(cy - 1, cy + 2), slice(cx - 1, cx + 2))
    if not (last.labels[win] == 1).all():
        return "the last frame does not face the target"
    z = float(np.median(last.depth_m[win]))
    if not 0.5 * plan.standoff_m <= z <= 1.5 * plan.standoff_m + 0.01:
        return f"last-frame depth {z * 1000:.1f} mm vs standoff {plan.standoff_m * 1000:.1f} mm"
    return ""


def _plan(scene: BulletScene, cfg: BulletSequenceConfig, K: Intrinsics, rng: np.random.Generator,
          stats: PlanStats) -> tuple[ApproachPlan | None, str]:
    """Up to 4 reaches planned in ``scene`` until one passes the occlusion and view checks -> ``(plan or None, reason)``."""
    planner_cfg = replace(cfg.approach, max_target_occluded=1.0)  # its MuJoCo ray casts: checked here instead
    reason = ""
    for _ in range(4):
        try:
            cand = plan_approach(scene, planner_cfg, rng, stats=stats)
        except ConfigError as exc:
            return None, str(exc)
        occluded = _occlusion(scene, cand, cfg) if cfg.approach.max_target_occluded < 1.0 else 0.0
        if occluded > cfg.approach.max_target_occluded:
            reason, key = f"target occluded along the path ({occluded:.2f})", "target occluded along the path"
        else:
            reason = _check_views(scene, cand, cfg, K)
            key = "views: " + reason.split(" (")[0]
        if not reason:
            cand.params["max_target_occluded"] = occluded
            return cand, ""
        stats.accepted -= 1
        stats.reject(key)
    return None, reason


def generate_sequence(cfg: BulletSequenceConfig, seed: int | Seq[int], out_dir: str | Path) -> Path:
    """Render one approach sequence into ``out_dir`` (created atomically; replaced if it exists).

    Args:
        cfg: what to make.
        seed: an int or a sequence of ints (e.g. ``(seed, index)``); the same seed gives identical files.
        out_dir: the sequence folder to write.

    Returns:
        ``out_dir``.

    Raises:
        ConfigError: no valid scene and reach in ``cfg.max_tries`` scenes.
    """
    out_dir = Path(out_dir)
    seed_seq = seed_sequence(seed)
    rng = np.random.default_rng(seed_seq)
    K = cfg.intrinsics()
    stats = PlanStats()
    reason = ""
    for attempt in range(cfg.max_tries):
        with build_world(cfg.world, rng, K, max_depth_m=cfg.max_depth_m) as scene:
            plan, reason = _plan(scene, cfg, K, rng, stats)
            if plan is None:
                log.debug("sequence %s: scene %d rejected (%s)", out_dir.name, attempt, reason)
                continue
            meta_run = {"seed": seed_meta(seed_seq), "planning": {"scenes": attempt + 1, **stats.as_dict()}}
            return _write_sequence(scene, plan, cfg, K, out_dir, meta_run, seed_seq)
    raise ConfigError(f"sequence {out_dir}: no valid pybullet scene and reach in {cfg.max_tries} scenes "
                      f"(last: {reason})")


def renderer_info(scene: BulletScene) -> dict:
    """What rendered the frames, for meta.json."""
    return {"engine": "pybullet", "version": metadata.version("pybullet"), "renderer": "TinyRenderer (CPU)",
            "near_m": scene.near_m, "far_m": scene.far_m}


def _write_sequence(scene: BulletScene, plan: ApproachPlan, cfg: BulletSequenceConfig, K: Intrinsics, out_dir: Path,
                    meta_run: dict, seed_seq: np.random.SeedSequence) -> Path:
    """Render every frame of ``plan`` and write the sequence folder (atomically) -> ``out_dir``.

    ``seed_seq`` (the sequence's seed) seeds the camera effects through their own streams.
    """
    T_w_pb = inverse(plan.T_mj_cam[0])
    T_world_cams = np.einsum("ij,njk->nik", T_w_pb, plan.T_mj_cam)
    T_world_cams[0] = np.eye(4)
    writer = SequenceWriter(out_dir, K, fps=cfg.approach.fps, image_format=cfg.image_format)
    seg_dir = writer.extra_dir / "truth" / "seg"
    seg_dir.mkdir(parents=True)
    cam = camera_simulator(cfg.camera_effects, K, plan.T_mj_cam, cfg.approach.fps, seed_seq)
    try:
        with ThreadPoolExecutor(max_workers=1) as pool:  # encode files while the next frame renders
            futures = []
            for k, T in enumerate(plan.T_mj_cam):
                o = scene.render(T)
                rgb = o.rgb if cam is None else cam.frame(k, scene.render_rgb, depth_m=o.depth_m, sharp_rgb=o.rgb)
                futures.append(pool.submit(write_frame, writer, seg_dir, k, rgb, o.depth_m,
                                           o.labels.astype(np.uint16), T_world_cams[k]))
            for f in futures:
                f.result()
        truth = writer.extra_dir / "truth"
        (truth / "objects.json").write_text(json.dumps(objects_truth(scene, plan, T_w_pb), indent=1))
        (truth / "trajectory.json").write_text(
            json.dumps(trajectory_truth(plan, T_world_cams, T_w_pb, cfg.approach.fps), indent=1, default=json_default))
        head = {"generator": GENERATOR, "renderer": "pybullet", "render": renderer_info(scene)}
        meta = sequence_meta(head, scene, plan, cfg, meta_run, describe(cfg))
        return finish_sequence(writer, meta, cam, cfg.camera_effects)
    except BaseException:
        writer.abort()
        raise


def objects_truth(scene: BulletScene, plan: ApproachPlan, T_w_pb: F64) -> dict:
    """truth/objects.json: the objects, the target, the intended grasp and the table, world of the run."""
    objs = []
    for o in scene.objects:
        objs.append({
            "id": o.id, "name": o.name, "category": o.model.category, "split": o.model.split, "ycb": o.model.ycb,
            "dims_m": [float(x) for x in o.model.dims_m], "rest_pose": o.rest_pose, "is_target": o.id == 1,
            "T_world_obj": (T_w_pb @ o.T_mj_obj).tolist(), "mass_kg": o.model.mass_kg, "texture": o.texture,
        })
    R, t = T_w_pb[:3, :3], T_w_pb[:3, 3]
    return {
        "frame": "world = OpenCV camera frame of frame 0 (x right, y down, z forward), metres",
        "object_frame": "origin at the centre of the object's bounding box, z up when upright "
                        "(byogg.sim.pybullet_world.catalogue)",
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
            "T_world_table": (T_w_pb @ make_T(t=[0.0, 0.0, scene.table_top_z_m])).tolist(),
            "size_m": list(scene.table_size_m),
            "normal": (R @ np.array([0.0, 0.0, 1.0])).tolist(),
            "note": "table frame: origin at the centre of the table top, z up (the table-top plane is z = 0)",
        },
        "T_world_pybullet": T_w_pb.tolist(),
    }


def describe(cfg: BulletSequenceConfig) -> dict:
    """The config as plain data (for meta files and logs); ``camera_effects`` only when on."""
    d = json.loads(json.dumps(asdict(cfg), default=json_default))
    if d["camera_effects"] is None:
        del d["camera_effects"]
    return d


def _sequence_task(args: tuple) -> int:
    cfg, seed, index, out = args
    generate_sequence(cfg, (seed, index), Path(out) / sequence_name(index))
    return 1


def generate_sequences(n: int, seed: int, out: str | Path, cfg: BulletSequenceConfig | None = None, *,
                       workers: int = 2, progress: bool = True, start_index: int = 0,
                       executor: ExecutorConfig | None = None) -> list[Path]:
    """Make sequences ``start_index .. start_index + n - 1`` under ``out`` (``out/seq_000000`` ...), resumable.

    Sequence ``i`` uses the seed ``(seed, i)``; existing sequence folders are skipped. Local workers are spawned
    processes (a script calling this with ``workers > 1`` needs the ``if __name__ == "__main__":`` guard);
    ``executor`` runs them on a Ray cluster instead (:class:`byogg.parallel.ExecutorConfig`).
    """
    return make_sequences(_sequence_task, cfg or BulletSequenceConfig(), n, seed, out, workers=workers,
                          progress=progress, start_index=start_index, desc="sequences (pybullet)", executor=executor)
