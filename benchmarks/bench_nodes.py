"""Control and perception as two processes on loopback: the link's cost, and the same sessions as in one process.

``link``: the trigger's work (``Pipeline.on_trigger``: D0, the cloud, the grasps) at 640x480 with sensor depth and
antipodal grasps, in this process (``sensor`` + ``antipodal``) and through a perception node in another process
(``remote`` + ``remote``), frame by frame interleaved, for each way the frame travels (raw; raw image and
millimetre depth; png image and png depth; jpeg image and png depth). Reported: trigger-to-grasps of both, the paired difference (the link's
overhead on trigger-to-grasps), and the link's own time per trigger (each request's round trip less the node's
decode and compute); the remote grasps are checked to be the local ones (the same random stream).

``gsr``: ``byogg live --camera sim --emg sim --hand sim --trials N`` in one process, then the same with
``byogg node perception`` and ``byogg node control`` (sensor depth and antipodal grasps on the node), the same
seed; each session's trials.csv gives its GSR.

Results: ``benchmarks/results/bench_nodes_link.json`` and ``bench_nodes_gsr.json``, with the load average.

Usage::

    python benchmarks/bench_nodes.py link [--frames 20]
    python benchmarks/bench_nodes.py gsr [--trials 10] [--seed 0] [--budget 4.5]
"""

from __future__ import annotations

import argparse
import json
import os
import socket
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from common import write_result  # noqa: E402

from byogg.depth.remote import RemoteDepthConfig, RemoteDepthEstimator  # noqa: E402
from byogg.eval.trials import read_trials, summary_table  # noqa: E402
from byogg.geometry.camera import HANNES_640x480 as K  # noqa: E402
from byogg.grasp.remote import RemoteGraspGenerator, RemoteGraspsConfig  # noqa: E402
from byogg.io.images import quantize_depth_mm  # noqa: E402
from byogg.net.link import close_shared_links  # noqa: E402
from byogg.pipeline import Pipeline, PipelineConfig  # noqa: E402
from byogg.sim.analytic import make_demo_scene, render  # noqa: E402
from byogg.types import RgbFrame  # noqa: E402

SRC = Path(__file__).resolve().parents[1] / "src"
ENV = dict(os.environ, PYTHONPATH=f"{SRC}{os.pathsep}{os.environ.get('PYTHONPATH', '')}")
ENV.setdefault("MUJOCO_GL", "egl")
ENCODINGS = {"raw": ("raw", "raw"), "mm": ("raw", "mm"), "png": ("png", "png"), "jpeg": ("jpeg", "png")}


def _endpoint() -> str:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return f"tcp/127.0.0.1:{s.getsockname()[1]}"


def _byogg(*args: str) -> list[str]:
    return [sys.executable, "-m", "byogg.cli.main", *args]


def start_node(endpoint: str) -> subprocess.Popen:
    """``byogg node perception`` (sensor, antipodal) listening on ``endpoint``, once it says it serves."""
    p = subprocess.Popen(_byogg("node", "perception", "--listen", endpoint), env=ENV, stdout=subprocess.PIPE,
                         stderr=subprocess.DEVNULL, text=True)
    line: list[str] = []
    t = threading.Thread(target=lambda: line.append(p.stdout.readline()), daemon=True)
    t.start()
    t.join(180.0)
    if not line or "ready" not in line[0]:
        p.kill()
        raise SystemExit(f"the perception node did not start: {line}")
    return p


def frames(n: int) -> list[RgbFrame]:
    """``n`` reference frames (640x480) of seeded analytic scenes; depth in millimetre steps, as a sensor's."""
    out = []
    for seed in range(n):
        rng = np.random.default_rng(seed)
        demo = make_demo_scene(rng)
        T = demo.trajectory(rng=rng, n_frames=2)[0]
        rgb, depth, _ = render(demo.scene, K, T)
        out.append(RgbFrame(image_rgb_u8=rgb, intrinsics=K, timestamp_s=0.0, index=seed,
                            depth_sensor_m=quantize_depth_mm(depth)))
    return out


class _Timed:
    """Wraps a remote stage's ``call``: each request's round trip and the node's decode + compute (ms)."""

    def __init__(self, stage) -> None:
        self.stage, self.calls = stage, []
        inner = stage.call

        def call(build, decode):
            sizes = []

            def build_sized(rid):
                data = build(rid)
                sizes.append(len(data))
                return data

            reply = inner(build_sized, decode)
            t = stage.timings_ms
            self.calls.append({"round_trip": t.get("round_trip"), "node": t.get("decode", 0.0) + t.get("compute", 0.0),
                               "queued": t.get("queued", 0.0), "bytes": sizes[0]})
            return reply

        stage.call = call


def _p(x: list[float], q: float) -> float:
    return float(np.percentile(x, q))


def bench_link(n_frames: int) -> dict:
    ep = _endpoint()
    node = start_node(ep)
    try:
        fs = frames(n_frames)
        local = Pipeline.from_config(PipelineConfig())
        out = {}
        for name, (ienc, denc) in ENCODINGS.items():
            depth = RemoteDepthEstimator(RemoteDepthConfig(connect=(ep,), image_encoding=ienc, depth_encoding=denc,
                                                           timeout_s=30.0))
            grasps = RemoteGraspGenerator(RemoteGraspsConfig(connect=(ep,), timeout_s=30.0))
            td, tg = _Timed(depth), _Timed(grasps)
            remote = Pipeline(depth=depth, grasps=grasps, odometry=local.odometry, hand=local.hand)
            remote.on_trigger(fs[0])  # warm-up: the link connects, the node's first request
            local.on_trigger(fs[0])
            td.calls.clear()
            tg.calls.clear()
            t_local, t_remote, link, same = [], [], [], 0
            for f in fs:
                nd, ng = len(td.calls), len(tg.calls)
                t0 = time.perf_counter()
                r_remote = remote.on_trigger(f)
                t1 = time.perf_counter()
                r_local = local.on_trigger(f)
                t2 = time.perf_counter()
                t_remote.append(1e3 * (t1 - t0))
                t_local.append(1e3 * (t2 - t1))
                calls = td.calls[nd:] + tg.calls[ng:]
                link.append(sum(c["round_trip"] - c["node"] for c in calls))
                same += bool(np.array_equal(r_remote.grasps.contacts_m, r_local.grasps.contacts_m)
                             and np.array_equal(r_remote.depth.depth_m, r_local.depth.depth_m))
            diff = [r - loc for r, loc in zip(t_remote, t_local, strict=True)]
            out[name] = {
                "image_encoding": ienc, "depth_encoding": denc, "frames": len(fs),
                "trigger_to_grasps_local_ms": {"p50": _p(t_local, 50), "p95": _p(t_local, 95)},
                "trigger_to_grasps_remote_ms": {"p50": _p(t_remote, 50), "p95": _p(t_remote, 95)},
                "overhead_ms": {"p50": _p(diff, 50), "p95": _p(diff, 95)},
                "link_ms_per_trigger": {"p50": _p(link, 50), "p95": _p(link, 95)},
                "request_bytes": {"depth": td.calls[-1]["bytes"], "grasps": tg.calls[-1]["bytes"]},
                "same_result_as_in_process": f"{same}/{len(fs)}",
            }
            print(name, json.dumps(out[name]), flush=True)
        return out
    finally:
        close_shared_links()
        node.terminate()
        node.wait(10.0)


def _gsr(csv: Path) -> dict:
    (row,) = summary_table(read_trials(csv))
    return row


def _session(args: list[str], csv: Path) -> tuple[dict, float, str]:
    sets = [a for k in ("camera", "emg", "hand") for a in ("--set", f'live.{k}.params.trials_csv="{csv}"')]
    t0 = time.perf_counter()
    done = subprocess.run([*args, *sets], env=ENV, capture_output=True, text=True)
    if done.returncode != 0:
        raise SystemExit(f"{' '.join(args[3:6])} failed (exit {done.returncode}): {done.stderr.strip()[-800:]}")
    return _gsr(csv), time.perf_counter() - t0, done.stdout


def bench_gsr(n_trials: int, seed: int, budget_s: float) -> dict:
    common = ["--camera", "sim", "--emg", "sim", "--hand", "sim", "--trials", str(n_trials), "--seed", str(seed),
              "--no-status"]
    with tempfile.TemporaryDirectory() as tmp:
        work = Path(tmp)
        load0 = os.getloadavg()[0]
        single, wall_single, out_single = _session(_byogg("live", *common), work / "single.csv")
        load1 = os.getloadavg()[0]
        ep = _endpoint()
        node = start_node(ep)
        try:
            load2 = os.getloadavg()[0]
            two, wall_two, out_two = _session(_byogg("node", "control", *common, "--connect", ep, "--budget",
                                                     str(budget_s), "--no-publish"), work / "nodes.csv")
            load3 = os.getloadavg()[0]
        finally:
            node.terminate()
            node.wait(10.0)
    link_line = next((line for line in out_two.splitlines() if line.startswith("perception link:")), "")
    return {
        "trials": n_trials, "seed": seed, "budget_s": budget_s,
        "single_process": {"gsr": single["gsr_overall"], "row": single, "wall_s": wall_single,
                           "load_average_1min": [load0, load1], "summary": out_single.strip().splitlines()},
        "two_processes": {"gsr": two["gsr_overall"], "row": two, "wall_s": wall_two,
                          "load_average_1min": [load2, load3], "summary": out_two.strip().splitlines(),
                          "link": link_line},
        "gsr_difference": two["gsr_overall"] - single["gsr_overall"],
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = ap.add_subparsers(dest="what", required=True)
    a = sub.add_parser("link")
    a.add_argument("--frames", type=int, default=20)
    b = sub.add_parser("gsr")
    b.add_argument("--trials", type=int, default=10)
    b.add_argument("--seed", type=int, default=0)
    b.add_argument("--budget", type=float, default=4.5, help="the remote components' time budget (s)")
    args = ap.parse_args()
    load = os.getloadavg()[0]
    if args.what == "link":
        result = {"config": {"size_wh": list(K.size_wh), "depth": "sensor", "grasps": "antipodal",
                             "transport": "zenoh, two processes, tcp/127.0.0.1"},
                  "load_average_1min": {"before": load}, "encodings": bench_link(args.frames)}
        result["load_average_1min"]["after"] = os.getloadavg()[0]
        path = write_result("bench_nodes_link", result)
    else:
        result = bench_gsr(args.trials, args.seed, args.budget)
        path = write_result("bench_nodes_gsr", result)
        print(json.dumps({k: result[k] for k in ("gsr_difference",)}), result["single_process"]["gsr"],
              result["two_processes"]["gsr"])
    print(f"-> {path}")


if __name__ == "__main__":
    main()
