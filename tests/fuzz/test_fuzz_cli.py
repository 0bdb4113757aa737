"""Fuzzed input to the command line: ``byogg run SEQ --out OUT`` on a damaged sequence folder or with a
damaged ``--config``, and ``byogg analyze pupil`` on a damaged trial table or recording. The command exits
0 with OUT complete, or exits 2 with one ``byogg: error:`` line naming the file and OUT not written (no
folder, no temporary sibling left); never a traceback. (``analyze pupil`` whose every trial is unusable
writes its complete report, which gives each trial's reason, and exits 2 naming it.)"""

from __future__ import annotations

import contextlib
import io
import json
import tempfile
from pathlib import Path

import numpy as np
from fuzz_harness import FUZZ, Files, check_reader, count, mutated_bytes
from hypothesis import given, settings
from hypothesis import strategies as st
from test_fuzz_config import damaged_config
from test_fuzz_sequence import _write, damaged_folder, valid_files
from test_fuzz_tables import _damage

from byogg.cli.main import main
from byogg.cogload.synthetic import SyntheticGazeConfig, make_synthetic_study
from byogg.io.tobii import write_synthetic_study

CLI = settings(FUZZ, max_examples=max(10, FUZZ.max_examples // 15))  # each case is a whole run (~0.6 s)
RUN_TIMEOUT_S = 120.0  # a whole run, figures drawn, on a loaded machine; the readers' cases have 10 s


def _byogg(argv: list[str]) -> tuple[int, str]:
    err = io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
        rc = main(argv)
    return rc, err.getvalue()


@CLI
@given(case=st.one_of(damaged_folder().map(lambda c: ("seq", c)), damaged_config().map(lambda c: ("config", c))))
def test_byogg_run_on_damaged_input_exits_2_in_one_line_and_writes_nothing(tmp_path_factory, case):
    what, value = case
    work = tmp_path_factory.mktemp("cli")
    seq, out = work / "seq", work / "out"
    argv = ["run", str(seq), "--out", str(out), "--depth", "sensor"]
    if what == "seq":
        _write(seq, value[0])
        named = seq
    else:
        _write(seq, valid_files(np.random.default_rng(0)))
        kind, data = value
        (work / "config.toml").write_bytes(data)
        argv += ["--config", str(work / "config.toml")]
        named = work / "config.toml"
    outcome, (rc, err) = check_reader("cli_run", lambda: _byogg(argv), names=[], timeout_s=RUN_TIMEOUT_S)
    assert "Traceback" not in err
    count("cli_run", f"exit_{rc}")
    left = sorted(p.name for p in work.iterdir() if p.name.startswith(".out"))
    assert not left, f"temporary output left behind: {left}"
    if rc == 0:
        assert json.loads((out / "result.json").read_text())["status"]
        return
    errors = [ln for ln in err.splitlines() if ln.startswith("byogg: error:")]
    assert rc == 2 and len(errors) == 1 and str(named) in errors[0], (rc, err)
    assert not out.exists(), "a failed run wrote its output folder"


def _pupil_study() -> dict[str, bytes]:
    root = Path(tempfile.mkdtemp(prefix="byogg-fuzz-pupil-"))
    trials = make_synthetic_study(np.random.default_rng(1), subjects=("S1",), n_trials=2,
                                  base=SyntheticGazeConfig(duration_s=2.0))
    write_synthetic_study(root, trials, fmt="csv")
    return {str(p.relative_to(root)): p.read_bytes() for p in root.rglob("*") if p.is_file()}


PUPIL = _pupil_study()


@st.composite
def damaged_pupil_study(draw) -> tuple[str, dict[str, bytes]]:
    files = dict(PUPIL)
    name = draw(st.sampled_from(sorted(files)))
    if draw(st.booleans()):
        files[name] = draw(mutated_bytes(files[name]))
    else:
        files[name] = _damage(files[name].decode(), draw).encode()
    return name, Files(files)


@CLI
@given(case=damaged_pupil_study())
def test_byogg_analyze_pupil_on_damaged_input_exits_2_in_one_line_and_writes_nothing(tmp_path_factory, case):
    name, files = case
    work = tmp_path_factory.mktemp("cli")
    for rel, data in files.items():
        (work / "study" / rel).parent.mkdir(parents=True, exist_ok=True)
        (work / "study" / rel).write_bytes(data)
    out = work / "out"
    argv = ["analyze", "pupil", "--trials", str(work / "study" / "trials.csv"), "--out", str(out), "--no-plot"]
    outcome, (rc, err) = check_reader("cli_analyze_pupil", lambda: _byogg(argv), names=[], timeout_s=RUN_TIMEOUT_S)
    assert "Traceback" not in err
    count("cli_analyze_pupil", f"exit_{rc}")
    assert not [p.name for p in work.iterdir() if p.name.startswith(".out")], "temporary output left behind"
    if rc == 0:
        assert json.loads((out / "pupil_report.json").read_text())["counts"]
        return
    errors = [ln for ln in err.splitlines() if ln.startswith("byogg: error:")]
    assert rc == 2 and len(errors) == 1, (rc, err)
    if "no trial could be analysed" in errors[0]:  # a complete analysis whose report says why each trial failed
        assert str(out / "pupil_report.json") in errors[0]
        assert json.loads((out / "pupil_report.json").read_text())["counts"]["trials_analysed"] == 0
        return
    assert str(work / "study") in errors[0], errors[0]
    assert not out.exists(), "a failed run wrote its output folder"
