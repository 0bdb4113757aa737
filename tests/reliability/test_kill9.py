"""kill -9 at random moments of real writes: ``byogg run``, ``byogg sim trials``, ``byogg train depth`` and
``byogg analyze pupil``, each a subprocess killed (SIGKILL, seeded moments) while it writes its output.

After every kill the output holds the old complete state or the new complete one (what the readers of
that output accept), never a mix or a half-written file; running the command again completes it, to the
same result as a run never interrupted.
"""

from __future__ import annotations

import csv
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from byogg.cogload.synthetic import SyntheticGazeConfig, make_synthetic_study
from byogg.geometry.camera import Intrinsics
from byogg.io.calibration import write_intrinsics
from byogg.io.images import read_rgb, write_depth_png, write_rgb
from byogg.io.sequence import open_sequence, read_emg_csv, write_emg_csv
from byogg.io.tobii import write_synthetic_study
from byogg.io.trajectory import read_tum

ROOT = Path(__file__).resolve().parents[2]
RNG = np.random.default_rng(2412)
pytestmark = pytest.mark.slow


def _env() -> dict[str, str]:
    """The subprocess' environment: this checkout's ``src`` (``BYOGG_SRC``: another tree, for mutation checks)."""
    return {**os.environ, "PYTHONPATH": os.pathsep.join([os.environ.get("BYOGG_SRC", str(ROOT / "src")), os.environ.get("PYTHONPATH", "")]),
            "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl"), "MPLBACKEND": "Agg"}


def _snapshot(folder: Path) -> set:
    """Names and modification times of what is in ``folder``, of ``folder`` and of its temporary siblings
    (``.NAME.*``): what changes when a writer starts writing it (``folder`` may be a file)."""
    out = set()
    for d, mine in ((folder.parent, lambda n: n == folder.name or n.startswith(f".{folder.name}.")),
                    (folder, lambda n: True)):
        if d.is_dir():
            for e in os.scandir(d):
                try:
                    if mine(e.name):
                        out.add((e.path, e.stat(follow_symlinks=False).st_mtime_ns))
                except FileNotFoundError:
                    pass
    return out


def byogg(*argv: str, kill_after_s: float | None = None, kill_when_written: Path | None = None) -> tuple[int, float]:
    """Run ``byogg argv`` in a subprocess; SIGKILL it after ``kill_after_s``, counted from the moment it starts
    writing into (or beside) the folder ``kill_when_written`` when that is given. Returns (exit code, seconds)."""
    t0 = time.monotonic()
    before = _snapshot(kill_when_written) if kill_when_written is not None else None
    p = subprocess.Popen([sys.executable, "-m", "byogg.cli.main", *argv], env=_env(), cwd=ROOT,
                         stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, start_new_session=True)
    try:
        if before is not None:
            while p.poll() is None and _snapshot(kill_when_written) == before:
                time.sleep(0.002)
        if kill_after_s is None:
            _, err = p.communicate(timeout=300)
            assert p.returncode == 0, err.decode()[-2000:]
        else:
            try:
                p.wait(timeout=kill_after_s)
            except subprocess.TimeoutExpired:
                os.killpg(p.pid, signal.SIGKILL)
            p.wait()
    finally:
        if p.poll() is None:
            os.killpg(p.pid, signal.SIGKILL)
            p.wait()
    return p.returncode, time.monotonic() - t0


def moments(total_s: float, n: int) -> list[float]:
    """``n`` seeded kill moments over a run of ``total_s`` (past the interpreter's start, before its end)."""
    return sorted(RNG.uniform(0.25 * total_s, 0.98 * total_s, n))


def _sequence(root: Path, n: int = 3, size: tuple[int, int] = (16, 12)) -> Path:
    """A sequence folder of ``n`` random frames with depth (``size`` = width, height px)."""
    rng = np.random.default_rng(0)
    w, h = size
    (root / "rgb").mkdir(parents=True)
    (root / "depth").mkdir()
    for i in range(n):
        write_rgb(root / "rgb" / f"{i:06d}.png", rng.integers(0, 256, (h, w, 3), dtype=np.uint8))
        write_depth_png(root / "depth" / f"{i:06d}.png", rng.uniform(0.3, 3.0, (h, w)))
    write_intrinsics(root / "intrinsics.txt",
                     Intrinsics(fx=0.8 * w, fy=0.8 * w, cx=w / 2, cy=h / 2, width_px=w, height_px=h))
    return root


def _hidden(folder: Path) -> list[str]:
    return sorted(p.name for p in folder.parent.iterdir() if p.name.startswith(f".{folder.name}."))


# --------------------------------------------------------------------------------------------------
# byogg run: OUT is replaced by an AtomicDir


def _run_state(out: Path) -> str:
    """``"old"`` (the marked previous run), ``"new"`` (a complete new run); fails on anything else."""
    names = {p.name for p in out.iterdir()}
    assert {"result.json", "grasps.json", "trajectory.txt", "depth0.png", "config.toml", "summary.png"} <= names
    json.loads((out / "result.json").read_text())
    json.loads((out / "grasps.json").read_text())
    read_tum(out / "trajectory.txt")
    return "old" if "old-run.txt" in names else "new"


def _without_timings(out: Path) -> dict:
    r = json.loads((out / "result.json").read_text())
    r.pop("timings_ms", None)
    return r


def test_byogg_run_killed_at_random_leaves_the_old_or_the_new_output_and_a_rerun_completes_it(tmp_path):
    seq, out = _sequence(tmp_path / "seq"), tmp_path / "out"
    args = ("run", str(seq), "--out", str(out), "--depth", "sensor")
    _, total = byogg(*args)
    reference = _without_timings(out)
    (out / "old-run.txt").write_text("the previous complete run\n")
    states = []
    for t in moments(total, 2):  # anywhere in the run
        byogg(*args, kill_after_s=t)
        states.append(_run_state(out))
    for t in RNG.uniform(0.0, 0.3, 3):  # while it writes OUT
        byogg(*args, kill_after_s=float(t), kill_when_written=out)
        states.append(_run_state(out))
    byogg(*args)  # the rerun: completes, and clears what the killed runs left
    assert _run_state(out) == "new" and _without_timings(out) == reference
    assert _hidden(out) == [], states


# --------------------------------------------------------------------------------------------------
# byogg sim trials: one atomic part per trial, resumed


def _trials_rows(path: Path) -> list[dict]:
    with path.open() as f:
        return [{k: v for k, v in r.items() if k != "wall_s"} for r in csv.DictReader(f)]


def test_byogg_sim_trials_killed_at_random_keeps_whole_parts_and_resumes_to_the_same_table(tmp_path):
    pytest.importorskip("mujoco")
    args = ["sim", "trials", "--method", "b-ssc", "--set", "study.subjects=1", "--set", "study.trials_per_object=2",
            "--set", 'study.objects=["small_box"]', "--set", "study.workers=1", "--no-progress", "--out"]
    _, total = byogg(*args, str(tmp_path / "ref"))
    reference = _trials_rows(tmp_path / "ref" / "trials.csv")
    out = tmp_path / "out"
    kills = [(t, None) for t in moments(total, 1)] + [(float(RNG.uniform(0.0, 0.2)), out / "parts")]
    for t, watch in kills:  # anywhere in the study, then as it writes a part
        (out / "parts").mkdir(parents=True, exist_ok=True)
        byogg(*args, str(out), kill_after_s=t, kill_when_written=watch)
        for part in (out / "parts").glob("trial_*.json") if (out / "parts").is_dir() else []:
            json.loads(part.read_text())  # every part whole
        if (out / "trials.csv").exists():
            assert len(_trials_rows(out / "trials.csv")) == len(reference)
    byogg(*args, str(out))
    assert _trials_rows(out / "trials.csv") == reference


# --------------------------------------------------------------------------------------------------
# byogg train depth: last.pt / best.pt / metrics.csv atomic, resumed from last.pt


def _planes(root: Path) -> Path:
    w, h = 64, 48
    rng = np.random.default_rng(0)
    (root / "rgb").mkdir(parents=True)
    (root / "depth").mkdir()
    v, u = np.mgrid[0:h, 0:w]
    for i in range(6):
        d = rng.uniform(0.4, 1.2) + rng.uniform(-0.004, 0.004) * (u - w / 2)
        rgb = (127 + 100 * np.sin(u / rng.uniform(2, 6) / d)[..., None] * np.array([1.0, 0.6, 0.3])).astype(np.uint8)
        write_rgb(root / "rgb" / f"{i:06d}.png", np.ascontiguousarray(rgb))
        write_depth_png(root / "depth" / f"{i:06d}.png", d)
    write_intrinsics(root / "intrinsics.txt", Intrinsics(fx=60.0, fy=60.0, cx=31.5, cy=23.5, width_px=w, height_px=h))
    return root


TRAIN_TOML = """
[model]
name = "tiny"
[model.params]
encoder_channels = [4, 8, 8, 12, 16]
encoder_blocks = [0, 1, 1, 1, 1]
decoder_channels = [4, 8, 8, 12]
[data]
input_size_wh = [64, 48]
limit_train = 4
[train]
epochs = 2
batch_size = 2
lr = 1e-3
warmup_steps = 1
seed = 3
device = "cpu"
num_threads = 1
checkpoint_every_steps = 1
"""


def _checkpoint(path: Path):
    return pytest.importorskip("torch").load(path, map_location="cpu", weights_only=False)


def test_byogg_train_killed_at_random_keeps_loadable_checkpoints_and_resumes_to_the_same_weights(tmp_path):
    torch = pytest.importorskip("torch")
    data = _planes(tmp_path / "data")
    (tmp_path / "train.toml").write_text(TRAIN_TOML)
    args = ["train", "depth", "--config", str(tmp_path / "train.toml"), "--data", str(data), "--val", str(data),
            "--no-progress", "--out"]
    _, total = byogg(*args, str(tmp_path / "ref"))
    ref = _checkpoint(tmp_path / "ref" / "last.pt")
    out = tmp_path / "out"
    kills = [(t, None) for t in moments(total, 1)] + [(float(RNG.uniform(0.0, 0.3)), out / "last.pt")]
    for t, watch in kills:  # anywhere in the run, then as it writes a checkpoint
        out.mkdir(exist_ok=True)
        byogg(*args, str(out), kill_after_s=t, kill_when_written=watch)
        for name in ("last.pt", "best.pt"):
            if (out / name).exists():
                assert "model" in _checkpoint(out / name)  # loads whole
        if (out / "metrics.csv").exists():
            rows = list(csv.reader((out / "metrics.csv").read_text().splitlines()))
            assert rows and all(len(r) == len(rows[0]) for r in rows)  # whole rows under the header
    byogg(*args, str(out))
    got = _checkpoint(out / "last.pt")
    assert got["epoch"] == ref["epoch"]
    for k, v in ref["model"].items():
        torch.testing.assert_close(got["model"][k], v, rtol=1e-5, atol=1e-6)


# --------------------------------------------------------------------------------------------------
# byogg analyze pupil: the output folder through an AtomicDir


def _pupil_study(root: Path) -> Path:
    trials = make_synthetic_study(np.random.default_rng(1), subjects=("S1",), n_trials=2,
                                  base=SyntheticGazeConfig(duration_s=3.0))
    return write_synthetic_study(root, trials, fmt="csv")


def test_byogg_analyze_pupil_killed_at_random_leaves_the_old_or_the_new_folder(tmp_path):
    table = _pupil_study(tmp_path / "study")
    out = tmp_path / "out"
    args = ("analyze", "pupil", "--trials", str(table), "--out", str(out))
    _, total = byogg(*args)
    reference = (out / "pupil_trials.csv").read_text()
    (out / "pupil_report.json").write_text(json.dumps({"marker": "old"}))  # the old state, told apart
    kills = [(t, None) for t in moments(total, 1)] + [(float(t), out) for t in RNG.uniform(0.0, 0.3, 2)]
    for t, watch in kills:  # anywhere in the run, then while it writes OUT
        byogg(*args, kill_after_s=t, kill_when_written=watch)
        names = sorted(p.name for p in out.iterdir())
        report = json.loads((out / "pupil_report.json").read_text())
        assert "pupil_trials.csv" in names and "pupil_summary.csv" in names
        assert report.get("marker") == "old" or report["files"]["trials"] == str(out / "pupil_trials.csv")
    byogg(*args)
    assert (out / "pupil_trials.csv").read_text() == reference and _hidden(out) == []


# --------------------------------------------------------------------------------------------------
# byogg live --record: frames and side files atomic, emg.csv and log.jsonl appended, meta.json checkpointed


def test_byogg_live_record_killed_at_random_leaves_a_recording_the_sequence_reader_opens(tmp_path):
    seq = _sequence(tmp_path / "seq", n=90, size=(64, 48))
    t = np.arange(0.0, 3.0, 0.01)
    write_emg_csv(seq / "emg.csv", np.stack([t, np.full_like(t, 0.2), np.full_like(t, 0.2)], 1))
    rec = tmp_path / "rec"
    args = ("live", "--camera", "folder", "--emg", "csv", "--set", f"live.camera.params.path={seq}",
            "--set", f"live.emg.params.path={seq / 'emg.csv'}", "--no-status", "--record", str(rec))
    opened = []
    for i, delay in enumerate(RNG.uniform(0.2, 2.0, 3)):  # from the moment the recording starts
        if rec.exists():
            rec.rename(tmp_path / f"rec{i}")
        byogg(*args, kill_after_s=float(delay), kill_when_written=rec)
        frames = sorted((rec / "rgb").glob("*.png")) if (rec / "rgb").is_dir() else []
        for f in frames:
            read_rgb(f)  # every frame file whole
        if (rec / "emg.csv").exists():
            read_emg_csv(rec / "emg.csv")  # a torn last line is left out, the rest reads
        if frames and (rec / "intrinsics.txt").exists():
            s = open_sequence(rec)
            assert 0 < len(s) <= len(frames) and s.frame(len(s) - 1).image_rgb_u8.shape == (48, 64, 3)
            opened.append(len(s))
    assert opened, "no kill left a recording with frames"
