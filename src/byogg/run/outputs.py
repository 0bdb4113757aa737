"""Write a replay's outputs in the run contract (docs/design.md, the run contract), atomically.

```
OUT/result.json      run summary
OUT/grasps.json      {"grasps": [{"T_world_grasp", "contact_m", "centre_m", "approach", "baseline", "width_m", "score"}]}
OUT/trajectory.txt   TUM lines, T_world_cam of every processed frame
OUT/depth0.png       uint16 mm depth used for F0
OUT/summary.png      F0 with grasps, depth, top view with trajectory and the selected grasp
OUT/config.toml      the complete run configuration (`byogg run SEQ --config OUT/config.toml` runs it again)
```
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from byogg import __version__
from byogg.geometry.se3 import transform_points
from byogg.io.images import write_depth_png
from byogg.io.outputs import AtomicDir, write_json
from byogg.io.toml import write_toml
from byogg.io.trajectory import write_tum
from byogg.run.result import RunResult
from byogg.types import GraspSet
from byogg.viz.summary import write_summary_png

__all__ = ["grasps_to_json", "result_to_json", "summary_lines", "write_run"]


def grasps_to_json(grasps: GraspSet) -> dict[str, Any]:
    T = grasps.poses()
    c = grasps.centres_m()
    return {
        "frame": "world (camera of F0)",
        "grasps": [
            {
                "T_world_grasp": T[i],
                "contact_m": grasps.contacts_m[i],
                "centre_m": c[i],
                "approach": grasps.approaches[i],
                "baseline": grasps.baselines[i],
                "width_m": grasps.widths_m[i],
                "score": grasps.scores[i],
            }
            for i in range(len(grasps))
        ],
    }


def result_to_json(res: RunResult, *, sequence: str = "") -> dict[str, Any]:
    sel = None
    g = res.reference.grasps if res.reference is not None else None
    if res.selected is not None and g is not None:
        gi = g[res.selected]
        sel = {
            "index": res.selected,
            "T_world_grasp": gi.T_grasp,
            "contact_m": gi.contact_m,
            "centre_m": gi.centre_m,
            "width_m": gi.width_m,
            "score": gi.score,
            "distance_m": next((p.distance_m for p in res.poses if p.index == res.grasp_frame), None),
            "rule": res.selection_rule,
            "executable_preferred": res.executable_preferred,
        }
    hand = None
    if res.command is not None:
        hand = res.command.as_dict()
        if res.command.ik is not None:
            hand["ik"] = {"success": res.command.ik.success, "iterations": res.command.ik.iterations,
                          "residual": res.command.ik.residual, "reason": res.command.ik.reason}
    return {
        "version": __version__,
        "sequence": sequence,
        "status": res.status,
        "trigger_frame": res.trigger_frame,
        "reference_frame": res.reference.frame.index if res.reference is not None else None,
        "searches": res.searches,
        "grasp_frame": res.grasp_frame,
        "selected": sel,
        "hand": hand,
        "timings_ms": res.timings_ms,
        "components": res.components,
        "n_frames": res.n_frames,
        "n_processed": len(res.poses),
        "n_grasps": len(g) if g is not None else 0,
        "tracking_lost_frames": [p.index for p in res.poses if not p.tracking_ok],
        "last_candidate": res.last_candidate,
        "hand_log": res.hand_log,
        "transitions": res.transitions,
    }


def _frames(n: int) -> str:
    return f"{n} approach frame" + ("" if n == 1 else "s")


def summary_lines(res: RunResult) -> list[str]:
    """The short human summary (also printed by the CLI)."""
    g = res.reference.grasps if res.reference is not None else None
    t = res.timings_ms
    lines = [f"status: {res.status}"]
    if res.trigger_frame is None:
        lines.append(f"no start trigger in {res.n_frames} frames")
        return lines
    lines.append(f"trigger at frame {res.trigger_frame}; {len(g) if g is not None else 0} grasp candidates; "
                 f"{len(res.poses)} frames tracked ({sum(not p.tracking_ok for p in res.poses)} lost)")
    if res.reference is not None and res.reference.searches:
        lines.append(f"the trigger frame gave no grasp; the grasps come from frame {res.reference.frame.index} "
                     f"({_frames(res.searches)} tried as the reference)")
    elif res.searches:
        lines.append(f"the trigger frame gave no grasp, nor did the {_frames(res.searches)} tried after it")
    if res.grasp_frame is not None and res.selected is not None and g is not None:
        dt = res.poses[-1].timestamp_s - res.poses[0].timestamp_s
        gi = g[res.selected]
        rule = {"distance": "distance trigger", "arrival": "arrival at the surface"}.get(res.selection_rule or "", "")
        lines.append(f"approach ended at frame {res.grasp_frame} after {dt:.2f} s"
                     f"{f' ({rule})' if rule else ''}; selected grasp #{res.selected} "
                     f"(width {100 * gi.width_m:.1f} cm, score {gi.score:.2f})")
    if res.command is not None:
        c = res.command
        lines.append(f"Hannes: WPS {c.wps_deg:+.1f} deg (cmd {c.wps_cmd}), WFE {c.wfe_deg:+.1f} deg (cmd {c.wfe_cmd}), "
                     f"fingers {c.fingers:.2f} (cmd {c.fingers_cmd})")
    def f(k: str) -> str:
        v = t.get(k)
        return "-" if v is None else f"{v:.1f}"
    lines.append(f"timings [ms]: depth {f('depth')}, point cloud {f('pointcloud')}, grasps {f('grasps')}, "
                 f"odometry+selection median {f('odometry_median')} / p95 {f('odometry_p95')}, mapping {f('mapping')}")
    lines.append("components: " + ", ".join(f"{k}={v}" for k, v in res.components.items()))
    return lines


_CONFIG_HEADER = """byogg run configuration, complete (every component's parameters resolved).
Run it again: byogg run SEQ --config config.toml --out OUT"""


def write_run(
    out: str | Path,
    res: RunResult,
    *,
    sequence: str = "",
    gt_T_world_cams: np.ndarray | None = None,
    config: Mapping[str, Any] | None = None,
) -> Path:
    """Write all outputs of ``res`` to ``out`` atomically; returns ``out``.

    Args:
        config: the run's complete configuration document (:func:`byogg.run.config.run_config_table`),
            written as ``config.toml``; ``None``: no config.toml.
    """
    out = Path(out)
    with AtomicDir(out) as tmp:
        if config is not None:
            write_toml(tmp / "config.toml", config, header=_CONFIG_HEADER)
        write_json(tmp / "result.json", result_to_json(res, sequence=sequence))
        g = res.reference.grasps if res.reference is not None else GraspSet.empty()
        write_json(tmp / "grasps.json", grasps_to_json(g))
        write_tum(tmp / "trajectory.txt", [p.timestamp_s for p in res.poses], [p.T_world_cam for p in res.poses])
        T_world_image, points_world = None, None
        if res.reference is not None:
            frame0, depth0 = res.reference.frame, res.reference.depth.depth_m
            points_world = res.reference.cloud.points_cam_m
            if res.reference.searches:  # the grasps come from a later frame: drawn on it, the cloud in F0
                T_world_image = res.reference.T_world_ref
                points_world = transform_points(T_world_image, points_world)
        else:
            assert res.first_frame is not None
            frame0 = res.first_frame
            depth0 = np.zeros((frame0.intrinsics.height_px, frame0.intrinsics.width_px), np.float32)
        write_depth_png(tmp / "depth0.png", depth0)
        gt = None
        if gt_T_world_cams is not None and res.poses and res.trigger_frame is not None:
            idx = [p.index for p in res.poses]
            G = np.asarray(gt_T_world_cams)
            if max(idx) < len(G):
                # Ground truth is in the world of frame 0 of the recording; re-base it on F0.
                T0_inv = np.linalg.inv(G[res.trigger_frame])
                gt = np.einsum("ij,njk->nik", T0_inv, G[idx])
        write_summary_png(
            tmp / "summary.png",
            image0_rgb_u8=frame0.image_rgb_u8,
            depth0_m=depth0,
            intrinsics=frame0.intrinsics,
            grasps=g,
            selected=res.selected,
            T_world_cams=[p.T_world_cam for p in res.poses],
            tracking_ok=[p.tracking_ok for p in res.poses],
            points_m=points_world,
            gt_T_world_cams=gt,
            text_lines=summary_lines(res),
            title=f"byogg run: {sequence}" if sequence else "byogg run",
            T_world_image=T_world_image,
            image_label="F0" if T_world_image is None else f"frame {frame0.index} (the reference)",
        )
    return out
