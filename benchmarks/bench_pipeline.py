"""Speed of the pipeline's two hot paths at 640x480 on this machine.

* approach loop: odometry (`anchored`) + nearest-grasp selection, per frame (target: median <= 5 ms, p95 <= 15 ms);
* trigger-to-grasps: point cloud (20 000 samples) + grasps (`antipodal`) (target: <= 150 ms).

Each is reported in wall time (``time.perf_counter``) and in the process's CPU time
(``time.process_time``, every thread of the process). On a shared machine the wall time grows with the
other work's load while the CPU time stays near what a quiet machine of the same kind shows.

Inputs: approach sequences rendered by the analytic RGB-D renderer (byogg.sim.analytic), seeded; or, with
``--sequences-dir DIR``, the sequence folders under DIR (e.g. MuJoCo approaches from ``byogg synth sequences``),
trigger at frame 0, sensor depth.
With ``--frame-budget-ms MS`` the pipeline runs with that per-frame budget (``PipelineConfig.frame_budget_ms``:
the odometry defers its upkeep past it, :meth:`byogg.odometry.AnchoredOdometry.update_by`); the result records
the budget and the frames over it.
Run: ``python benchmarks/bench_pipeline.py [--sequences 5] [--sequences-dir DIR] [--frame-budget-ms 10]``.
"""

from __future__ import annotations

import argparse
import sys
import time
from collections.abc import Iterator
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from common import stats_ms, write_result  # noqa: E402

from byogg.geometry.camera import HANNES_640x480 as K  # noqa: E402
from byogg.io.sequence import open_sequence  # noqa: E402
from byogg.pipeline import Pipeline, PipelineConfig  # noqa: E402
from byogg.pointcloud import depth_to_cloud  # noqa: E402
from byogg.sim.analytic import make_demo_scene, render  # noqa: E402
from byogg.types import RgbFrame  # noqa: E402


def analytic_sequences(n: int, n_frames: int) -> Iterator[list[RgbFrame]]:
    """``n`` seeded approaches of the analytic renderer, ``n_frames`` frames each (640x480)."""
    for seed in range(n):
        rng = np.random.default_rng(seed)
        demo = make_demo_scene(rng)
        frames = []
        for i, T in enumerate(demo.trajectory(rng=rng, n_frames=n_frames)):
            rgb, depth, _ = render(demo.scene, K, T)
            frames.append(RgbFrame(image_rgb_u8=rgb, intrinsics=K, timestamp_s=i / 30, index=i, depth_sensor_m=depth))
        yield frames


def folder_sequences(root: Path, n: int, n_frames: int) -> Iterator[list[RgbFrame]]:
    """The first ``n`` sequence folders under ``root`` (sorted), their first ``n_frames`` frames."""
    folders = sorted(p for p in root.iterdir() if (p / "rgb").is_dir())[:n]
    if not folders:
        raise SystemExit(f"--sequences-dir {root}: no sequence folder (with rgb/) in it")
    for p in folders:
        seq = open_sequence(p)
        yield [seq.frame(i) for i in range(min(n_frames, len(seq)))]


def cpu_trigger(pipe: Pipeline, frame: RgbFrame, seed: int) -> tuple[float, float]:
    """CPU seconds of the trigger's first cloud and grasps, as ``on_trigger`` draws them (same seed)."""
    rng = np.random.default_rng(seed)
    depth = pipe.depth.predict(frame)
    c0 = time.process_time()
    cloud = depth_to_cloud(depth, frame.image_rgb_u8, cfg=pipe.cloud_cfg, rng=rng)
    c1 = time.process_time()
    pipe.grasps.generate(cloud, rng=rng)
    return c1 - c0, time.process_time() - c1


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--sequences", type=int, default=5)
    ap.add_argument("--frames", type=int, default=60)
    ap.add_argument("--sequences-dir", type=Path, default=None,
                    help="sequence folders to run instead of the analytic scenes (frame 0 is the trigger)")
    ap.add_argument("--frame-budget-ms", type=float, default=0.0,
                    help="the pipeline's per-frame budget (0: none, the default configuration)")
    args = ap.parse_args()
    loop_s: list[float] = []
    loop_cpu_s: list[float] = []
    cloud_s: list[float] = []
    grasp_s: list[float] = []
    trig_cpu_s: list[float] = []
    n_grasps: list[int] = []
    over_budget = 0
    sequences = (analytic_sequences(args.sequences, args.frames) if args.sequences_dir is None
                 else folder_sequences(args.sequences_dir, args.sequences, args.frames))
    for seed, frames in enumerate(sequences):
        # the budget only when asked: compare.py runs this script against revisions without it
        budget = {"frame_budget_ms": args.frame_budget_ms} if args.frame_budget_ms > 0 else {}
        pipe = Pipeline.from_config(PipelineConfig(seed=seed, **budget))
        # Warm-up on the first sequence's reference frame, then time.
        if seed == 0:
            for _ in range(2):
                pipe.on_trigger(frames[0])
        c_cloud, c_grasps = cpu_trigger(pipe, frames[0], seed)
        trig_cpu_s.append(c_cloud + c_grasps)
        ref = pipe.on_trigger(frames[0])
        cloud_s.append(ref.timings_ms["pointcloud"] / 1e3)
        grasp_s.append(ref.timings_ms["grasps"] / 1e3)
        n_grasps.append(len(ref.grasps))
        for f in frames[1:]:
            t0, c0 = time.perf_counter(), time.process_time()
            step = pipe.track(f)
            over_budget += int(bool(args.frame_budget_ms > 0 and step.over_budget))
            loop_s.append(time.perf_counter() - t0)
            loop_cpu_s.append(time.process_time() - c0)
    trig = np.asarray(cloud_s) + np.asarray(grasp_s)
    data = {
        "inputs": "analytic" if args.sequences_dir is None else str(args.sequences_dir),
        "resolution": [K.width_px, K.height_px],
        "approach_loop_odometry_plus_selection": stats_ms(loop_s),
        "approach_loop_cpu": stats_ms(loop_cpu_s),
        "pointcloud": stats_ms(cloud_s),
        "grasps": stats_ms(grasp_s),
        "trigger_to_grasps": stats_ms(trig),
        "trigger_to_grasps_cpu": stats_ms(trig_cpu_s),
        "grasps_per_scene_median": float(np.median(n_grasps)),
        "frame_budget_ms": args.frame_budget_ms,
        "frames_over_budget": over_budget,
        "targets": {"approach_loop_median_ms": 5.0, "approach_loop_p95_ms": 15.0, "trigger_to_grasps_ms": 150.0},
    }
    path = write_result("bench_pipeline" if args.sequences_dir is None else "bench_pipeline_sequences", data)
    a, t = data["approach_loop_odometry_plus_selection"], data["trigger_to_grasps"]
    ac, tc = data["approach_loop_cpu"], data["trigger_to_grasps_cpu"]
    print(f"approach loop (odometry + selection) 640x480: median {a['median_ms']:.2f} ms, IQR {a['iqr_ms']:.2f}, "
          f"p95 {a['p95_ms']:.2f} ms over {a['n']} frames (CPU median {ac['median_ms']:.2f}, p95 {ac['p95_ms']:.2f} ms)")
    print(f"trigger-to-grasps (cloud + grasps): median {t['median_ms']:.1f} ms, IQR {t['iqr_ms']:.1f} ms over {t['n']} scenes "
          f"(cloud {data['pointcloud']['median_ms']:.1f}, grasps {data['grasps']['median_ms']:.1f}; "
          f"CPU median {tc['median_ms']:.1f} ms); {data['grasps_per_scene_median']:.0f} grasps per scene")
    print(f"written: {path}")


if __name__ == "__main__":
    main()
