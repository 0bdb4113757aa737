"""Fuzzed study tables: a ``trials.csv`` of ``byogg sim trials`` (read by ``byogg eval trials``) and a
trial table of ``byogg analyze pupil`` (byogg's or the trial logger's).

A valid table, then a cell set to a wrong type, NaN, a huge number or a huge field, a row cut or
doubled, a column removed, the header damaged, or bytes mutated (not UTF-8, NUL bytes). Reading gives
the trials (a trial table reports each unusable row with its reason: skip-and-count) or one
InputError line naming the file.
"""

from __future__ import annotations

import numpy as np
from fuzz_harness import FUZZ, Files, check_reader, count, mutated_bytes, weird_number
from hypothesis import given
from hypothesis import strategies as st

from byogg.cogload.pupil.results import TrialSpec
from byogg.eval.trials import read_trials
from byogg.io.pupil_csv import read_trial_table, write_trial_table
from byogg.io.trials_csv import ALL_COLUMNS, write_trials_csv


def _valid(tmp) -> dict[str, bytes]:
    rows = []
    for i in range(4):
        row = {c: 0.5 * i for c in ALL_COLUMNS}
        row.update(trial=i + 1, subject=1 + i % 2, object="can", method="byogg", outcome="success" if i % 2 else "fail",
                   failure_reason="", depth="tiny", grasps="antipodal", odometry="anchored", seed=7 + i, attempts=1)
        rows.append(row)
    write_trials_csv(tmp / "trials.csv", rows)
    specs = [TrialSpec(subject=f"S{i % 2}", method="byogg", trial=str(i), recording=f"rec{i}.csv",
                       start_s=0.5 * i, stop_s=0.5 * i + 2.0) for i in range(4)]
    write_trial_table(tmp / "table.csv", specs)
    logger = ("Trial,Subject,Object,Outcome,Total Time,Start,Stop,Folder\n"
              + "".join(f"{i},S1,can,{'Success' if i % 2 else 'Fail'},{3.0 + i},10:00:0{i},10:00:0{i + 3},rec{i}\n"
                        for i in range(1, 4)))
    return {"trials.csv": (tmp / "trials.csv").read_bytes(), "table.csv": (tmp / "table.csv").read_bytes(),
            "logger.csv": logger.encode()}


VALID = _valid(__import__("pathlib").Path(__import__("tempfile").mkdtemp(prefix="byogg-fuzz-tables-")))


def _damage(text: str, draw) -> str:
    lines = text.splitlines()
    i = draw(st.integers(0, len(lines) - 1))
    cells = lines[i].split(",")
    j = draw(st.integers(0, len(cells) - 1))
    how = draw(st.sampled_from(["cell", "cell", "cell", "drop_cell", "cut_line", "dup_line", "huge_field", "quote"]))
    if how == "cell":
        cells[j] = str(draw(st.one_of(weird_number(), st.sampled_from(["success", "FAIL", "ok", "", " "]))))
    elif how == "drop_cell":
        del cells[j]
    elif how == "huge_field":
        cells[j] = "7" * 200_000
    elif how == "quote":
        cells[j] = '"' + cells[j]
    if how == "cut_line":
        lines[i] = lines[i][: draw(st.integers(0, len(lines[i])))]
    elif how == "dup_line":
        lines.insert(i, lines[i])
    else:
        lines[i] = ",".join(cells)
    return "\n".join(lines) + "\n"


@st.composite
def damaged_table(draw) -> tuple[str, Files]:
    name = draw(st.sampled_from(sorted(VALID)))
    data = VALID[name]
    if draw(st.integers(0, 3)) == 0:
        data = draw(mutated_bytes(data))
    else:
        data = _damage(data.decode(), draw).encode()
    return name, Files({name: data})


@FUZZ
@given(case=damaged_table())
def test_a_damaged_study_table_reads_or_fails_in_one_line_naming_it(tmp_path_factory, case):
    name, files = case
    path = tmp_path_factory.mktemp("table") / name
    path.write_bytes(files[name])
    if name == "trials.csv":
        outcome, trials = check_reader("trials_csv", lambda: read_trials(path), names=[path])
        if outcome == "ok":
            assert all(isinstance(t.success, bool) for t in trials)
        return
    reader = "trial_table" if name == "table.csv" else "trial_logger_csv"
    outcome, value = check_reader(reader, lambda: read_trial_table(path, method="byogg"), names=[path])
    if outcome == "ok":
        specs, skipped, _ = value
        for s in specs:
            assert s.start_s is None or np.isfinite(s.start_s)
            assert s.stop_s is None or np.isfinite(s.stop_s)
        if skipped:
            count(reader, "skipped_and_counted")
