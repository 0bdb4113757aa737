"""Fuzzed eye-tracking recordings: Tobii Pro Glasses 3 folders, Pro Lab TSV exports, plain pupil CSVs.

A valid recording (synthetic, 0.4 s) in each format, then damaged: a cell or a JSON field set to a wrong
type, NaN, a huge number or a huge field, a row or line cut, bytes mutated (inside the gzip stream or of
the compressed file). A reader returns a recording whose report counts what it skipped, or raises one
InputError line naming the file; never anything else.
"""

from __future__ import annotations

import gzip
import json
from pathlib import Path

import numpy as np
from fuzz_harness import FUZZ, Files, check_reader, count, mutated_bytes, weird_number
from hypothesis import given
from hypothesis import strategies as st

from byogg.cogload.synthetic import SyntheticGazeConfig, synthetic_recording
from byogg.io.pupil_csv import read_pupil_csv, write_pupil_csv
from byogg.io.tobii import read_g3_recording, read_prolab_tsv, write_g3_recording, write_prolab_tsv
from byogg.io.tobii.load import load_recording


def _valid(root: Path) -> dict[str, dict[str, bytes]]:
    syn = synthetic_recording(np.random.default_rng(5), SyntheticGazeConfig(duration_s=0.4, blink_rate_hz=2.0))
    out: dict[str, dict[str, bytes]] = {}
    g3 = write_g3_recording(root / "g3", syn.recording, gaze3d_mm=syn.gaze3d_mm)
    out["g3"] = {p.name: p.read_bytes() for p in g3.iterdir()}
    write_prolab_tsv(root / "rec.tsv", [("R1", syn.recording), ("R2", syn.recording)])
    out["tsv"] = {"rec.tsv": (root / "rec.tsv").read_bytes()}
    write_pupil_csv(root / "rec.csv", syn.recording)
    out["csv"] = {"rec.csv": (root / "rec.csv").read_bytes()}
    return out


VALID = _valid(Path(__import__("tempfile").mkdtemp(prefix="byogg-fuzz-gaze-")))


def _damage_table(text: str, sep: str, draw) -> str:
    lines = text.splitlines()
    i = draw(st.integers(0, len(lines) - 1))
    cells = lines[i].split(sep)
    j = draw(st.integers(0, len(cells) - 1))
    how = draw(st.sampled_from(["cell", "cell", "drop_cell", "cut_line", "huge_field", "dup_line", "nul"]))
    if how == "cell":
        cells[j] = str(draw(weird_number()))
    elif how == "drop_cell":
        del cells[j]
    elif how == "huge_field":
        cells[j] = "9" * draw(st.sampled_from([200_000, 1_000_000]))
    elif how == "nul":
        cells[j] = cells[j] + "\0"
    if how == "cut_line":
        lines[i] = lines[i][: draw(st.integers(0, len(lines[i])))]
    elif how == "dup_line":
        lines.insert(i, lines[i])
    else:
        lines[i] = sep.join(cells)
    return "\n".join(lines) + "\n"


def _damage_jsonl(text: str, draw) -> str:
    lines = text.splitlines()
    i = draw(st.integers(0, len(lines) - 1))
    obj = json.loads(lines[i])
    node, keys = obj, []
    while isinstance(node, dict) and node and draw(st.booleans()):
        k = draw(st.sampled_from(sorted(node)))
        keys.append(k)
        if not isinstance(node[k], dict):
            break
        node = node[k]
    value = draw(st.one_of(weird_number(), st.lists(weird_number(), max_size=4)))
    if isinstance(node, dict) and keys and keys[-1] in node:
        node[keys[-1]] = value
    else:
        obj = value
    lines[i] = json.dumps(obj)
    return "\n".join(lines) + "\n"


@st.composite
def damaged_recording(draw) -> tuple[str, dict[str, bytes]]:
    fmt = draw(st.sampled_from(sorted(VALID)))
    files = dict(VALID[fmt])
    name = draw(st.sampled_from(sorted(files)))
    data = files[name]
    how = draw(st.sampled_from(["bytes", "structure", "structure"]))
    if name.endswith(".gz"):
        text = gzip.decompress(data).decode()
        if how == "bytes" and draw(st.booleans()) or not text.strip():
            files[name] = draw(mutated_bytes(data, keep_header=10))  # the compressed stream damaged
        elif how == "bytes":
            files[name] = gzip.compress(draw(mutated_bytes(text.encode())))
        else:
            files[name] = gzip.compress(_damage_jsonl(text, draw).encode())
    elif how == "bytes":
        files[name] = draw(mutated_bytes(data))
    elif name == "recording.g3":
        meta = json.loads(data)
        key = draw(st.sampled_from(sorted(meta)))
        meta[key] = draw(st.one_of(weird_number(), st.dictionaries(st.sampled_from(["file", "samples"]),
                                                                    weird_number(), max_size=2)))
        files[name] = json.dumps(meta).encode()
    else:
        sep = "\t" if name.endswith(".tsv") else ","
        files[name] = _damage_table(data.decode("utf-8"), sep, draw).encode("utf-8")
    if draw(st.integers(0, 9)) == 0:
        del files[name]
    return fmt, Files(files)


READERS = {"g3": read_g3_recording, "tsv": lambda p: read_prolab_tsv(p, recording_name="R1"), "csv": read_pupil_csv}


def test_the_undamaged_recordings_read_whole(tmp_path):
    for fmt, files in VALID.items():
        (tmp_path / fmt).mkdir()
        for name, data in files.items():
            (tmp_path / fmt / name).write_bytes(data)
        rec = READERS[fmt](tmp_path / fmt if fmt == "g3" else tmp_path / fmt / f"rec.{fmt}")
        assert len(rec) == 40 and rec.report.n_corrupt == 0


def _check_recording(rec) -> None:
    r = rec.report
    assert r.n_samples == len(rec.t_s) > 0 and r.n_corrupt >= 0 and r.n_out_of_order >= 0
    assert np.all(np.isfinite(rec.t_s)) and np.all(np.diff(rec.t_s) > 0)
    for a in (rec.pupil_left_mm, rec.pupil_right_mm):
        assert a.shape == rec.t_s.shape and not np.any(a[np.isfinite(a)] <= 0)


@FUZZ
@given(case=damaged_recording())
def test_a_damaged_recording_is_read_with_its_skips_counted_or_fails_in_one_line(tmp_path_factory, case):
    fmt, files = case
    root = tmp_path_factory.mktemp(fmt)
    for name, data in files.items():
        (root / name).write_bytes(data)
    target = root if fmt == "g3" else root / f"rec.{fmt}"
    read = READERS[fmt]
    outcome, rec = check_reader(f"gaze_{fmt}", lambda: read(target), names=[root])
    if outcome == "ok":
        _check_recording(rec)
        if rec.report.n_corrupt:
            count(f"gaze_{fmt}", "skipped_and_counted")
        if fmt == "tsv":  # one recording of a multi-recording export, by name
            check_reader(f"gaze_{fmt}", lambda: load_recording(f"{target}#R2"), names=[root])
