"""A study: every trial of a :class:`StudyConfig`, in worker processes, into ``OUT/trials.csv``.

``OUT`` holds ``config.toml`` (the complete resolved study, :func:`byogg.sim.trials.config.study_table`; it
reproduces the rows), ``parts/trial_NNNNN.json`` (one row per trial, written as each ends: a study that was
stopped resumes where it was, when its config is the same) and ``trials.csv`` (:mod:`byogg.io.trials_csv`).

The rows depend only on the config, not on the number of workers: each trial's seeds are
``(seed, subject, trial)`` and each worker owns one pipeline (:class:`TrialRunner`), which every attempt
resets. Workers are *spawned* processes (each makes its own GL context), so a script calling
:func:`run_study` with ``workers > 1`` needs the usual ``if __name__ == "__main__":`` guard.
"""

from __future__ import annotations

import json
import logging
import multiprocessing as mp
import os
import pickle
import queue
import traceback
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from tqdm import tqdm

from byogg.errors import InputError
from byogg.io.atomic import write_text_atomic
from byogg.io.outputs import check_out_dir
from byogg.io.toml import read_toml, write_toml
from byogg.io.trials_csv import write_trials_csv
from byogg.pipeline import Pipeline
from byogg.sim.trials.components import build_pipeline
from byogg.sim.trials.config import StudyConfig, study_table
from byogg.sim.trials.result import TrialResult, TrialSpec, plan_trials
from byogg.sim.trials.trial import run_trial

__all__ = ["TrialRunner", "run_study", "study_trials"]

log = logging.getLogger(__name__)

_HEADER = (
    "The resolved study config: byogg sim trials --config config.toml --out OUT reproduces its trials.csv."
)


class TrialRunner:
    """Runs trials of one study in one process and owns its byogg pipeline (built at the first byogg trial)."""

    def __init__(self, cfg: StudyConfig) -> None:
        self.cfg = cfg
        self._pipeline: Pipeline | None = None

    def pipeline(self) -> Pipeline:
        if self._pipeline is None:
            self._pipeline = build_pipeline(self.cfg)
        return self._pipeline

    def run(self, spec: TrialSpec, video_dir: str | Path | None = None) -> TrialResult:
        pipe = self.pipeline() if self.cfg.study.method == "byogg" else None
        return run_trial(spec, self.cfg, pipeline=pipe, video_dir=video_dir)

    def run_to(self, parts: Path, spec: TrialSpec, video_dir: str | Path | None) -> None:
        """Run ``spec`` and write its row to ``parts/trial_NNNNN.json``."""
        res = self.run(spec, video_dir)
        write_text_atomic(_part(parts, spec), json.dumps(res.row()))


def _part(parts: Path, spec: TrialSpec) -> Path:
    return parts / f"trial_{spec.trial:05d}.json"


def study_trials(cfg: StudyConfig) -> list[TrialSpec]:
    """Every trial of the study, in the subjects' session orders."""
    s = cfg.study
    return plan_trials(s.subjects, s.trials_per_object, s.objects, s.seed)


def _same_study(a: dict[str, Any], b: dict[str, Any]) -> bool:
    """Whether two resolved study tables give the same rows (the number of workers aside)."""

    def key(t: dict[str, Any]) -> dict[str, Any]:
        return {**t, "study": {k: v for k, v in t.get("study", {}).items() if k != "workers"}}

    return key(a) == key(b)


def run_study(
    cfg: StudyConfig,
    out: str | Path,
    *,
    progress: bool = True,
    video_trials: Sequence[int] = (),
) -> tuple[Path, list[TrialResult]]:
    """Run a study and write ``out/config.toml``, ``out/parts/`` and ``out/trials.csv``.

    Trials already in ``out/parts`` of the same study (``config.toml``, workers aside) are not run again;
    parts of another study, or of a folder without ``config.toml``, are removed. ``video_trials`` are run
    again and recorded into ``out/videos``.

    Returns:
        ``(path of trials.csv, the rows in trial order)``.

    Raises:
        InputError: ``out`` cannot be written, or a ``video_trials`` number is not a trial of the study.
        ByoggError: byogg's pipeline cannot be made.
        Exception: anything else a trial raises (a bug) ends the study, whichever worker it was in.
    """
    out = check_out_dir(out)
    specs = study_trials(cfg)
    bad = [t for t in video_trials if not 1 <= t <= len(specs)]
    if bad:
        raise InputError(f"--video: expected trial numbers in 1..{len(specs)}, got {bad}")
    parts = out / "parts"
    parts.mkdir(parents=True, exist_ok=True)
    table = study_table(cfg)
    cfg_file = out / "config.toml"
    if not cfg_file.is_file() or not _same_study(read_toml(cfg_file, error=InputError), table):
        for p in parts.glob("trial_*.json"):
            p.unlink()
    write_toml(cfg_file, table, header=_HEADER)
    todo = [s for s in specs if not _part(parts, s).exists() or s.trial in video_trials]
    vdir = str(out / "videos")
    tasks = [(s, vdir if s.trial in video_trials else None) for s in todo]
    bar = tqdm(
        total=len(specs),
        initial=len(specs) - len(todo),
        desc=f"trials {cfg.study.method}",
        unit="trial",
        disable=not progress,
        dynamic_ncols=True,
    )
    try:
        workers = min(cfg.study.workers, max(1, len(tasks)))
        if workers <= 1:
            runner = TrialRunner(cfg)
            for spec, video in tasks:
                runner.run_to(parts, spec, video)
                bar.update(1)
        else:
            _run_in_workers(cfg, parts, tasks, workers, bar)
    finally:
        bar.close()
    results = [TrialResult(**json.loads(_part(parts, s).read_text())) for s in specs]
    return write_trials_csv(out / "trials.csv", [r.row() for r in results]), results


def _worker_main(cfg: StudyConfig, parts: str, tasks: Any, done: Any) -> None:
    """A worker process: runs trials from ``tasks`` until ``None``; reports each (or its exception) on ``done``."""
    os.environ.setdefault("MUJOCO_GL", "egl")
    logging.getLogger("byogg").setLevel(logging.WARNING)
    runner = TrialRunner(cfg)
    trial = 0
    try:
        while (task := tasks.get()) is not None:
            spec, video = task
            trial = spec.trial
            runner.run_to(Path(parts), spec, video)
            done.put(("done", trial, None, ""))
    except BaseException as exc:  # reported to the study, which raises it: nothing is recorded as a result
        try:
            pickle.dumps(exc)
        except Exception:
            exc = RuntimeError(f"{type(exc).__name__}: {exc}")
        done.put(("error", trial, exc, traceback.format_exc()))


def _run_in_workers(cfg: StudyConfig, parts: Path, tasks: list, workers: int, bar: tqdm) -> None:
    """``tasks`` in ``workers`` spawned processes, each with its own :class:`TrialRunner`; the first exception
    of any worker stops them all and is raised here (with the worker's traceback as a note)."""
    ctx = mp.get_context("spawn")
    q_tasks, q_done = ctx.Queue(), ctx.Queue()
    for t in tasks:
        q_tasks.put(t)
    for _ in range(workers):
        q_tasks.put(None)
    procs = [
        ctx.Process(target=_worker_main, args=(cfg, str(parts), q_tasks, q_done)) for _ in range(workers)
    ]
    for p in procs:
        p.start()
    try:
        remaining = len(tasks)
        while remaining:
            try:
                kind, trial, exc, tb = q_done.get(timeout=1.0)
            except queue.Empty:
                ended = [p.exitcode for p in procs if p.exitcode is not None]
                if len(ended) < len(procs) and not any(ended):
                    continue  # still working
                try:  # what an ended worker sent last is in the queue already
                    kind, trial, exc, tb = q_done.get(timeout=2.0)
                except queue.Empty:
                    raise RuntimeError(
                        f"sim trials: a worker process ended before its trials (exit codes {ended})"
                    ) from None
            if kind == "error":
                exc.add_note(f"in trial {trial}, in a worker process:\n{tb}")
                raise exc
            remaining -= 1
            bar.update(1)
    finally:
        for p in procs:
            if p.is_alive():
                p.terminate()
        for p in procs:
            p.join()
