"""A study: every trial of a :class:`StudyConfig`, in worker processes, into ``OUT/trials.csv``.

``OUT`` holds ``config.toml`` (the complete resolved study, :func:`byogg.sim.trials.config.study_table`; it
reproduces the rows), ``parts/trial_NNNNN.json`` (one row per trial, written as each ends: a study that was
stopped resumes where it was, when its config is the same) and ``trials.csv`` (:mod:`byogg.io.trials_csv`).

The rows depend only on the config, not on the executor or the number of workers: each trial's seeds
are ``(seed, subject, trial)`` and each worker process owns one pipeline (:class:`TrialRunner`), which
every attempt resets. A trial is a unit of :mod:`byogg.parallel` (local processes or Ray tasks; its
part file is its marker). Local workers are *spawned* processes (each makes its own GL context), so a
script calling :func:`run_study` with ``workers > 1`` needs the usual ``if __name__ == "__main__":`` guard.
"""

from __future__ import annotations

import json
import logging
import pickle
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from byogg.errors import InputError
from byogg.io.atomic import write_text_atomic
from byogg.io.outputs import check_out_dir
from byogg.io.toml import read_toml, write_toml
from byogg.io.trials_csv import write_trials_csv
from byogg.parallel import ExecutorConfig, Unit, run_units
from byogg.pipeline import Pipeline
from byogg.sim.trials.components import build_pipeline
from byogg.sim.trials.config import StudyConfig, study_table
from byogg.sim.trials.result import TrialResult, TrialSpec, plan_trials
from byogg.sim.trials.trial import run_trial

__all__ = ["TrialRunner", "run_study", "study_trials", "trial_units"]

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
    executor: ExecutorConfig | None = None,
) -> tuple[Path, list[TrialResult]]:
    """Run a study and write ``out/config.toml``, ``out/parts/`` and ``out/trials.csv``.

    Trials already in ``out/parts`` of the same study (``config.toml``, workers aside) are not run again;
    parts of another study, or of a folder without ``config.toml``, are removed. ``video_trials`` are run
    again and recorded into ``out/videos``. ``executor`` runs the trials (default: local processes, the
    study's ``workers``); the rows do not depend on it.

    Returns:
        ``(path of trials.csv, the rows in trial order)``.

    Raises:
        InputError: ``out`` cannot be written, or a ``video_trials`` number is not a trial of the study.
        ByoggError: byogg's pipeline cannot be made.
        Exception: anything else a trial raises (a bug) ends the study, whichever worker it was in (a note
            names the trial and holds the worker's traceback).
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
    executor = executor or ExecutorConfig(workers=cfg.study.workers)
    try:
        run_units(trial_units(cfg, todo, video_trials), out, executor, progress=progress,
                  desc=f"trials {cfg.study.method}", unit="trial", total=len(specs), initial=len(specs) - len(todo))
    finally:
        _RUNNERS.clear()  # trials run in this process: its pipeline is not kept past the study
    results = [TrialResult(**json.loads(_part(parts, s).read_text())) for s in specs]
    return write_trials_csv(out / "trials.csv", [r.row() for r in results]), results


_RUNNERS: dict[bytes, TrialRunner] = {}  # this process's runner of the study it runs (one at a time)


def _trial_unit(args: tuple, root: Path) -> None:
    """A unit of :func:`run_study`: one trial's row into ``root/parts`` (videos into ``root/videos``)."""
    cfg, spec, video = args
    key = pickle.dumps(cfg)
    if key not in _RUNNERS:
        _RUNNERS.clear()
        _RUNNERS[key] = TrialRunner(cfg)
    parts = root / "parts"
    parts.mkdir(parents=True, exist_ok=True)
    _RUNNERS[key].run_to(parts, spec, str(root / "videos") if video else None)


def trial_units(cfg: StudyConfig, specs: Sequence[TrialSpec], video_trials: Sequence[int] = ()) -> list[Unit]:
    """One :class:`byogg.parallel.Unit` per trial of ``specs`` (marker ``parts/trial_NNNNN.json``)."""
    return [
        Unit(key=f"trial {s.trial}", fn=_trial_unit, args=(cfg, s, s.trial in video_trials),
             marker=f"parts/{_part(Path(), s).name}")
        for s in specs
    ]
