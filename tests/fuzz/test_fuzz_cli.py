"""Fuzzed input to the command line: ``byogg run SEQ --out OUT`` on a damaged sequence folder or with a
damaged ``--config``. The command exits 0 with OUT complete, or exits 2 with one ``byogg: error:`` line
naming the file and OUT not written (no folder, no temporary sibling left); never a traceback."""

from __future__ import annotations

import contextlib
import io
import json

import numpy as np
from fuzz_harness import FUZZ, check_reader, count
from hypothesis import given, settings
from hypothesis import strategies as st
from test_fuzz_config import damaged_config
from test_fuzz_sequence import _write, damaged_folder, valid_files

from byogg.cli.main import main

CLI = settings(FUZZ, max_examples=max(10, FUZZ.max_examples // 15))  # each case is a whole run (~0.6 s)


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
    outcome, (rc, err) = check_reader("cli_run", lambda: _byogg(argv), names=[])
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
