"""A synthetic study on disk: its recordings in any accepted format, and the trial table that lists them."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

from byogg.cogload.pupil import TrialSpec
from byogg.errors import InputError
from byogg.io.pupil_csv import write_pupil_csv, write_trial_table
from byogg.io.tobii.g3 import write_g3_recording
from byogg.io.tobii.prolab import write_prolab_tsv

__all__ = ["write_synthetic_study"]


def write_synthetic_study(root: str | Path, trials: Sequence[Any], *, fmt: str = "g3") -> Path:
    """Write a synthetic study (:func:`byogg.cogload.synthetic.make_synthetic_study`) and its trial table.

    Every trial becomes a recording (``g3``: a Glasses 3 folder; ``csv``: a plain CSV; ``tsv``: one
    Pro Lab export per subject with one recording per trial) under ``root/recordings``, and
    ``root/trials.csv`` lists them (whole recordings as trial windows).

    Returns:
        The trial table's path.
    """
    root = Path(root)
    (root / "recordings").mkdir(parents=True, exist_ok=True)
    specs = []
    if fmt == "tsv":
        by_subject: dict[str, list[Any]] = {}
        for t in trials:
            by_subject.setdefault(t.subject, []).append(t)
        for subj, ts in by_subject.items():
            p = root / "recordings" / f"{subj}.tsv"
            write_prolab_tsv(p, [(f"{t.method}-{t.trial}", t.data.recording) for t in ts], participant=subj)
            specs += [
                TrialSpec(
                    subject=t.subject,
                    method=t.method,
                    trial=str(t.trial),
                    recording=f"recordings/{subj}.tsv#{t.method}-{t.trial}",
                )
                for t in ts
            ]
    else:
        for t in trials:
            name = f"{t.subject}_{t.method}_{t.trial}"
            if fmt == "g3":
                write_g3_recording(
                    root / "recordings" / name, t.data.recording, gaze3d_mm=t.data.gaze3d_mm, name=name
                )
                rec = f"recordings/{name}"
            elif fmt == "csv":
                write_pupil_csv(root / "recordings" / f"{name}.csv", t.data.recording)
                rec = f"recordings/{name}.csv"
            else:
                raise InputError(f"write_synthetic_study: fmt must be g3, csv or tsv, got {fmt!r}")
            specs.append(TrialSpec(subject=t.subject, method=t.method, trial=str(t.trial), recording=rec))
    return write_trial_table(root / "trials.csv", specs)
