"""Soak: a long ``byogg live --camera sim`` session and 1000 simulated trials, with memory, file descriptors and
threads sampled, and the live loop's latency drift.

Two parts, each in processes of its own, sampled every ``--sample-s`` seconds from outside (resident memory from
psutil when it is installed, else ``/proc/PID/status`` VmRSS; open file descriptors from ``/proc/PID/fd``;
threads from ``/proc/PID/status``):

* ``live``: the library form of ``byogg live --camera sim --emg sim --hand sim`` (the study's settings, as
  ``--trials``; the simulated user does the study's trials in real time, 320x240 at 30 fps) for ``--minutes``
  (``live.duration_s``), in a child process whose observer keeps each frame's processing time (received to
  processed) and each command's capture-to-command latency. Reported: resident memory growth after the
  warm-up, fds and threads (first, last, most), and the drift: p50 / p99 of the first tenth of the session's
  frames against the last tenth.
* ``trials``: ``byogg sim trials --method byogg --depth sensor`` on ``--trials`` trials (subjects x the five
  objects x trials per object), the palm camera at 320x240 (the live sim camera's size: about half the render
  time of 640x480, the same code), ``--workers`` processes; every process of its tree sampled.

The warm-up is the first ``--warmup-frac`` of the run (at least one sample); growth is the median of the last
three samples over the median of the first three after the warm-up, less one. Limits: growth <= 5 %, fds and
threads no more at the end than after the warm-up (+2 for a transient one), the last tenth's p50 within 25 %
(+2 ms) of the first's; ``ok`` says whether all hold (``--short``: all but the growth and the drift). Results: ``benchmarks/results/soak.json`` (``--short``:
``soak_short.json``).

Usage::

    python benchmarks/soak.py                      # 30 min live + 1000 trials (each part alone: --only)
    python benchmarks/soak.py --short              # ~30 s: 12 s live, 5 trials (the CI's test)
    python benchmarks/soak.py --render RESULT.json ...   # the results as markdown tables (docs/results/soak.md)
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path
from typing import Any

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from common import write_result  # noqa: E402

try:
    import psutil  # optional: resident memory and the process tree
except ImportError:  # pragma: no cover - /proc is enough on Linux
    psutil = None

GROWTH_LIMIT_PCT = 5.0
DRIFT_LIMIT = 0.25  # the last tenth's p50 within 25 % (plus 2 ms) of the first tenth's
CAMERA_320 = ["trial.camera.fx=304.81855", "trial.camera.fy=304.3876", "trial.camera.cx=161.60085",
              "trial.camera.cy=123.5608", "trial.camera.width_px=320", "trial.camera.height_px=240"]


# -- sampling ------------------------------------------------------------------------------------------------
def _status(pid: int) -> dict[str, int]:
    out: dict[str, int] = {}
    with open(f"/proc/{pid}/status") as f:
        for line in f:
            k, _, v = line.partition(":")
            if k in ("VmRSS", "Threads"):
                out[k] = int(v.split()[0])
    return out


def _children(pid: int) -> list[int]:
    if psutil is not None:
        try:
            return [c.pid for c in psutil.Process(pid).children(recursive=True)]
        except psutil.Error:
            return []
    kids: list[int] = []
    try:
        for task in os.listdir(f"/proc/{pid}/task"):
            with open(f"/proc/{pid}/task/{task}/children") as f:
                kids += [int(x) for x in f.read().split()]
    except OSError:
        return kids
    return kids + [g for k in kids for g in _children(k)]


_GONE: tuple[type[BaseException], ...] = (OSError, KeyError) + ((psutil.Error,) if psutil is not None else ())


def sample(pid: int) -> dict[str, Any] | None:
    """One process's resident memory (bytes), open fds and threads; None once it is gone."""
    try:
        st = _status(pid)
        rss = psutil.Process(pid).memory_info().rss if psutil is not None else 1024 * st["VmRSS"]
        fds = len(os.listdir(f"/proc/{pid}/fd"))
    except _GONE:
        return None
    return {"rss": int(rss), "fds": fds, "threads": st.get("Threads", 0)}


class Sampler:
    """Samples a process and its descendants every ``period_s`` (a thread) until :meth:`stop`."""

    def __init__(self, pid: int, period_s: float) -> None:
        self.pid, self.period_s = pid, period_s
        self.t0 = time.monotonic()
        self.samples: dict[int, list[tuple[float, dict[str, Any]]]] = {}
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def _run(self) -> None:
        while not self._stop.is_set():
            t = time.monotonic() - self.t0
            for pid in [self.pid, *_children(self.pid)]:
                s = sample(pid)
                if s is not None:
                    self.samples.setdefault(pid, []).append((t, s))
            self._stop.wait(self.period_s)

    def stop(self) -> None:
        self._stop.set()
        self._thread.join(5.0)


def growth(series: list[tuple[float, dict[str, Any]]], warmup_s: float) -> dict[str, Any]:
    """Memory growth after ``warmup_s``, fds and threads, of one process's samples."""
    after = [s for t, s in series if t >= warmup_s] or [series[-1][1]]
    first = after[:3]
    last = after[-3:]
    rss0 = float(np.median([s["rss"] for s in first]))
    rss1 = float(np.median([s["rss"] for s in last]))
    return {
        "samples": len(series), "duration_s": series[-1][0] - series[0][0],
        "rss_start_mb": series[0][1]["rss"] / 2**20, "rss_after_warmup_mb": rss0 / 2**20, "rss_end_mb": rss1 / 2**20,
        "rss_max_mb": max(s["rss"] for _, s in series) / 2**20,
        "rss_growth_pct": 100.0 * (rss1 - rss0) / rss0 if rss0 else 0.0,
        "fds_after_warmup": first[0]["fds"], "fds_end": last[-1]["fds"], "fds_max": max(s["fds"] for _, s in series),
        "threads_after_warmup": first[0]["threads"], "threads_end": last[-1]["threads"],
        "threads_max": max(s["threads"] for _, s in series),
        "rss_series_mb": [[round(t, 1), round(s["rss"] / 2**20, 1)] for t, s in series[:: max(1, len(series) // 120)]],
    }


JUDGE_GROWTH = True  # --short: a run of seconds is all warm-up; only fds, threads and the runs themselves count


def _held(g: dict[str, Any]) -> bool:
    return ((g["rss_growth_pct"] <= GROWTH_LIMIT_PCT or not JUDGE_GROWTH) and g["fds_end"] <= g["fds_after_warmup"] + 2
            and g["threads_end"] <= g["threads_after_warmup"] + 2)


# -- the live part -------------------------------------------------------------------------------------------
def _child_live(seconds: float, out_path: str) -> None:
    """The live session (this process): ``byogg live --camera sim --emg sim --hand sim`` for ``seconds``."""
    from byogg.live.config import build_live_config  # noqa: PLC0415  (the child's own imports)
    from byogg.live.events import CommandSent, FrameProcessed  # noqa: PLC0415
    from byogg.live.session import run_session  # noqa: PLC0415

    class Latencies:
        """Keeps the latencies in arrays filled in advance (the soak's own bookkeeping must not grow)."""

        def __init__(self, n: int) -> None:
            self.frames = np.full((n, 2), np.nan)  # (processed_s, processed - received in ms)
            self.commands = np.full((max(1000, n // 50), 2), np.nan)  # (t_s, capture to command in ms)
            self.nf = self.nc = 0

        def handle(self, ev: Any) -> None:
            if isinstance(ev, FrameProcessed) and self.nf < len(self.frames):
                self.frames[self.nf] = (ev.processed_s, 1e3 * (ev.processed_s - ev.received_s))
                self.nf += 1
            elif isinstance(ev, CommandSent) and ev.capture_s is not None and self.nc < len(self.commands):
                self.commands[self.nc] = (ev.t_s, 1e3 * (ev.t_s - ev.capture_s))
                self.nc += 1

        def close(self) -> None:
            pass

    more = [f'live.{c}.params.overrides=["study.subjects=60"]' for c in ("camera", "emg", "hand")]
    cfg = build_live_config(camera="sim", emg="sim", hand="sim", trials=1500, duration_s=seconds, status=False,
                            overrides=more)
    lat = Latencies(int(35 * seconds) + 1000)  # 30 fps and some
    out = run_session(cfg, observers=[lat])
    s = out.summary
    Path(out_path).write_text(json.dumps({
        "exit_code": out.exit_code, "frames": lat.frames[:lat.nf].tolist(), "commands": lat.commands[:lat.nc].tolist(),
        "attempts": s.get("attempts_started"), "end": s.get("end"), "tick_ms": s.get("tick_ms"),
        "frames_summary": s.get("frames"),
    }))


def _tenths(rows: list[tuple[float, float]]) -> dict[str, Any]:
    if len(rows) < 20:
        return {"n": len(rows)}
    v = np.array([x for _, x in rows])
    k = max(1, len(v) // 10)
    first, last = v[:k], v[-k:]
    p = {f"{name}_{q}": float(np.percentile(a, q)) for name, a in (("first", first), ("last", last)) for q in (50, 99)}
    return {"n": len(v), **p, "p50_drift_ms": p["last_50"] - p["first_50"], "p99_drift_ms": p["last_99"] - p["first_99"]}


def run_live(minutes: float, sample_s: float, warmup_frac: float) -> dict[str, Any]:
    seconds = 60.0 * minutes
    with tempfile.TemporaryDirectory(prefix="byogg-soak-") as tmp:
        out_path = Path(tmp) / "live.json"
        env = dict(os.environ, MUJOCO_GL=os.environ.get("MUJOCO_GL", "egl"))
        p = subprocess.Popen([sys.executable, __file__, "--child-live", str(seconds), str(out_path)], env=env)
        sampler = Sampler(p.pid, sample_s)
        code = p.wait()
        sampler.stop()
        if code != 0 or not out_path.exists():
            raise SystemExit(f"soak: the live session failed (exit {code})")
        child = json.loads(out_path.read_text())
    series = sampler.samples.get(p.pid, [])
    g = growth(series, warmup_frac * series[-1][0])
    frames, commands = _tenths(child["frames"]), _tenths(child["commands"])
    drift_ok = (not JUDGE_GROWTH or "first_50" not in frames
                or frames["last_50"] <= (1 + DRIFT_LIMIT) * frames["first_50"] + 2.0)
    return {"seconds": seconds, "exit_code": child["exit_code"], "attempts": child["attempts"],
            "end": child["end"], "tick_ms": child["tick_ms"], "frames": child["frames_summary"],
            "memory": g, "frame_processing_ms": frames, "capture_to_command_ms": commands,
            "ok": bool(_held(g) and drift_ok and child["exit_code"] == 0)}


# -- the trials part -----------------------------------------------------------------------------------------
def run_trials(n: int, workers: int, sample_s: float, warmup_frac: float) -> dict[str, Any]:
    per_object = 10 if n >= 50 else 1
    subjects = max(1, n // (5 * per_object))
    with tempfile.TemporaryDirectory(prefix="byogg-soak-trials-") as tmp:
        cmd = [sys.executable, "-m", "byogg.cli.main", "sim", "trials", "--method", "byogg", "--depth", "sensor",
               "--subjects", str(subjects), "--trials-per-object", str(per_object), "--seed", "0",
               "--workers", str(workers), "--no-progress", "--out", str(Path(tmp) / "out")]
        for s in CAMERA_320:
            cmd += ["--set", s]
        t0 = time.monotonic()
        p = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, env=dict(os.environ, MUJOCO_GL="egl"))
        sampler = Sampler(p.pid, sample_s)
        code = p.wait()
        sampler.stop()
        wall = time.monotonic() - t0
        rows = (Path(tmp) / "out" / "trials.csv").read_text().splitlines()[1:] if code == 0 else []
    procs = {}
    for pid, series in sampler.samples.items():
        if len(series) >= 4:
            procs[str(pid) if pid != p.pid else "main"] = growth(series, warmup_frac * series[-1][0])
    n_rows = len(rows)
    return {"trials": subjects * 5 * per_object, "trials_done": n_rows, "subjects": subjects,
            "trials_per_object": per_object, "workers": workers, "exit_code": code, "wall_s": wall,
            "s_per_trial": wall / n_rows if n_rows else None, "processes": procs,
            "ok": bool(code == 0 and n_rows == subjects * 5 * per_object and all(_held(g) for g in procs.values()))}


def render(parts: list[dict[str, Any]]) -> str:
    """Markdown tables of soak results (``--render``): the live session's and the trials' figures."""
    out = []
    for res in parts:
        load = f"load average {res['load_before'][0]:.1f} before, {res['load_after'][0]:.1f} after"
        if "live" in res:
            lv, m = res["live"], res["live"]["memory"]
            fp, cc = lv["frame_processing_ms"], lv["capture_to_command_ms"]
            out += [f"**Live session** ({lv['seconds'] / 60:.0f} min, {lv['attempts']} attempts, "
                    f"{lv['frames']['processed']} frames processed of {lv['frames']['received']}; {load}; "
                    f"commit {res.get('commit', '?')}):", "",
                    "| resident memory (MB): start, after warm-up, end, most | growth after warm-up | fds: "
                    "after warm-up, end, most | threads: after warm-up, end, most |", "|---|---|---|---|",
                    f"| {m['rss_start_mb']:.0f}, {m['rss_after_warmup_mb']:.0f}, {m['rss_end_mb']:.0f}, "
                    f"{m['rss_max_mb']:.0f} | {m['rss_growth_pct']:+.1f} % | {m['fds_after_warmup']}, {m['fds_end']}, "
                    f"{m['fds_max']} | {m['threads_after_warmup']}, {m['threads_end']}, {m['threads_max']} |", "",
                    "| latency (ms) | first tenth p50 / p99 | last tenth p50 / p99 |", "|---|---|---|"]
            for name, t in (("frame received to processed", fp), ("capture to command", cc)):
                if "first_50" in t:
                    out.append(f"| {name} (n = {t['n']}) | {t['first_50']:.1f} / {t['first_99']:.1f} | "
                               f"{t['last_50']:.1f} / {t['last_99']:.1f} |")
            out += ["", f"Limits held: {lv['ok']}.", ""]
        if "trials" in res:
            tr = res["trials"]
            out += [f"**Simulated trials** ({tr['trials_done']} of {tr['trials']}: {tr['subjects']} subjects x 5 "
                    f"objects x {tr['trials_per_object']}, {tr['workers']} workers, {tr['wall_s'] / 60:.0f} min, "
                    f"{tr['s_per_trial']:.2f} s per trial; {load}; commit {res.get('commit', '?')}):", "",
                    "| process | samples | resident memory (MB): after warm-up, end, most | growth after warm-up "
                    "| fds: after warm-up, end | threads: after warm-up, end |", "|---|---|---|---|---|---|"]
            for name, g in tr["processes"].items():
                out.append(f"| {'main' if name == 'main' else 'worker ' + name} | {g['samples']} | "
                           f"{g['rss_after_warmup_mb']:.0f}, {g['rss_end_mb']:.0f}, {g['rss_max_mb']:.0f} | "
                           f"{g['rss_growth_pct']:+.1f} % | {g['fds_after_warmup']}, {g['fds_end']} | "
                           f"{g['threads_after_warmup']}, {g['threads_end']} |")
            out += ["", f"Limits held: {tr['ok']}.", ""]
    return "\n".join(out)


def main() -> None:
    if len(sys.argv) >= 3 and sys.argv[1] == "--render":
        print(render([json.loads(Path(p).read_text()) for p in sys.argv[2:]]))
        return
    if len(sys.argv) == 4 and sys.argv[1] == "--child-live":
        _child_live(float(sys.argv[2]), sys.argv[3])
        return
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--minutes", type=float, default=30.0, help="the live session's length")
    ap.add_argument("--trials", type=int, default=1000, help="simulated trials (a multiple of 50)")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--sample-s", type=float, default=5.0)
    ap.add_argument("--warmup-frac", type=float, default=0.1)
    ap.add_argument("--only", choices=["live", "trials"], default=None)
    ap.add_argument("--short", action="store_true", help="12 s live, 5 trials on 1 worker, 1 s samples; the "
                    "memory growth and the drift are reported, not judged (seconds of a run are its warm-up)")
    ap.add_argument("--out", type=Path, default=None, help="the result's path (default benchmarks/results/)")
    a = ap.parse_args()
    if a.short:
        global JUDGE_GROWTH
        JUDGE_GROWTH = False
        a.minutes, a.trials, a.workers, a.sample_s, a.warmup_frac = 0.2, 5, 1, 1.0, 0.5
    load = os.getloadavg()
    res: dict[str, Any] = {"config": {k: (str(v) if isinstance(v, Path) else v) for k, v in vars(a).items()},
                           "load_before": load}
    if a.only in (None, "live"):
        res["live"] = run_live(a.minutes, a.sample_s, a.warmup_frac)
        print(json.dumps({"live": {k: res["live"][k] for k in ("memory", "frame_processing_ms", "ok")}}, indent=1))
    if a.only in (None, "trials"):
        res["trials"] = run_trials(a.trials, a.workers, a.sample_s, a.warmup_frac)
        print(json.dumps({"trials": {k: res["trials"][k] for k in ("trials_done", "s_per_trial", "ok")}}, indent=1))
    res["load_after"] = os.getloadavg()
    res["ok"] = all(res[k]["ok"] for k in ("live", "trials") if k in res)
    if a.out is not None:
        os.environ["BYOGG_BENCH_RESULT"] = str(a.out)
    path = write_result("soak_short" if a.short else "soak", res)
    print(f"{path}: ok={res['ok']}")


if __name__ == "__main__":
    main()
