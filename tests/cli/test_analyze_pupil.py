"""`byogg analyze pupil` end to end on Glasses 3 recordings written to disk."""

import csv
import gzip
import json
from collections import defaultdict

import click
import numpy as np
import pytest
from click.testing import CliRunner

from byogg.cli.analyze_cmd import analyze
from byogg.cogload.synthetic import MethodProfile, SyntheticGazeConfig, make_synthetic_study, study_truth_pct
from byogg.errors import InputError
from byogg.io.tobii import write_g3_recording, write_synthetic_study

METHODS = {
    "real-hand": MethodProfile(pupil_factor=1.0, fixation_mean_s=0.45),
    "ours": MethodProfile(pupil_factor=1.04, fixation_mean_s=0.35),
    "cc-ssc": MethodProfile(pupil_factor=1.10, fixation_mean_s=0.16),
}


@pytest.fixture(scope="module")
def study(tmp_path_factory):
    root = tmp_path_factory.mktemp("study")
    trials = make_synthetic_study(np.random.default_rng(7), subjects=("A1", "A2"), methods=METHODS, n_trials=4,
                                  base=SyntheticGazeConfig(duration_s=12.0, saccade_artefact_frac=-0.4))
    table = write_synthetic_study(root, trials, fmt="g3")
    return root, table, study_truth_pct(trials)


def _read(path):
    with open(path, newline="") as fh:
        return list(csv.DictReader(fh))


def _means(rows):
    acc = defaultdict(list)
    for r in rows:
        if r["pd_left_pct"]:
            acc[(r["subject"], r["method"])].append((float(r["pd_left_pct"]), float(r["pd_right_pct"])))
    return {k: np.mean(v, axis=0) for k, v in acc.items()}


def _run(args):
    res = CliRunner().invoke(analyze, args, catch_exceptions=True)
    return res


def test_done_when_on_files(study, tmp_path):
    root, table, truth = study
    res = _run(["pupil", "--trials", str(table), "--out", str(tmp_path / "out")])
    assert res.exit_code == 0, res.output + repr(res.exception)
    rows = _read(tmp_path / "out" / "pupil_trials.csv")
    assert list(rows[0])[:6] == ["subject", "method", "trial", "pd_left_pct", "pd_right_pct", "fixation_fraction"]
    assert len(rows) == 24 and all(r["status"] == "ok" and r["fixation_source"] == "ivt" for r in rows)
    est = _means(rows)
    err = {k: est[k] - np.array(truth[k]) for k in truth}
    assert max(float(np.max(np.abs(e))) for e in err.values()) < 1.0, err
    # more gaze switching: fewer samples on fixations
    ff = defaultdict(list)
    for r in rows:
        ff[r["method"]].append(float(r["fixation_fraction"]))
    assert np.mean(ff["cc-ssc"]) < np.mean(ff["real-hand"]) - 0.05
    # the analysis that ignores fixations is several points off on the high-switching method
    res = _run(["pupil", "--trials", str(table), "--out", str(tmp_path / "raw"), "--fixations", "none",
                "--blink-margin-s", "0", "--statistic", "mean", "--edge-trim", "0", "--no-plot"])
    assert res.exit_code == 0, res.output
    raw = _means(_read(tmp_path / "raw" / "pupil_trials.csv"))
    assert max(abs(raw[(s, "cc-ssc")] - np.array(truth[(s, "cc-ssc")])).max() for s in ("A1", "A2")) > 2.5
    # the other outputs
    out = tmp_path / "out"
    png = (out / "pupil_dilation.png").read_bytes()
    assert png[:8] == b"\x89PNG\r\n\x1a\n" and len(png) > 20_000
    stats = _read(out / "pupil_stats.csv")
    assert {"subject", "eye", "method_a", "method_b", "u_statistic", "p_value", "p_holm", "rank_biserial_r"} <= set(stats[0])
    assert len(stats) == 2 * 2 * 3  # subjects x eyes x method pairs
    s = next(r for r in stats if r["subject"] == "A1" and r["eye"] == "left" and r["method_a"] == "real-hand"
             and r["method_b"] == "cc-ssc")
    assert float(s["rank_biserial_r"]) == pytest.approx(-1.0)  # every cc-ssc trial larger than every real-hand one
    summ = _read(out / "pupil_summary.csv")
    assert len(summ) == 2 * 3 * 2 and {"mean_pct", "sd_pct", "median_pct", "n_trials"} <= set(summ[0])
    rep = json.loads((out / "pupil_report.json").read_text())
    assert rep["counts"]["trials_analysed"] == 24 and rep["counts"]["trials_skipped"] == 0
    assert rep["config"]["ivt"]["velocity_threshold_degps"] == 30.0 and "rank-biserial" in rep["effect_size"]


def test_problems_are_reported_and_the_rest_is_analysed(study, tmp_path):
    root, table, _ = study
    lines = table.read_text().splitlines()
    # a corrupt line in one recording
    rec1 = root / lines[1].split(",")[3]
    data = gzip.decompress((rec1 / "gazedata.gz").read_bytes()).decode().splitlines()
    data.insert(10, "{this is not json")
    data.insert(20, '{"type": "gaze", "timestamp": "soon"}')
    (rec1 / "gazedata.gz").write_bytes(gzip.compress(("\n".join(data) + "\n").encode()))
    # a recording without the left eye and a subject without baseline trials
    import dataclasses

    from byogg.cogload.synthetic import synthetic_recording

    sr = synthetic_recording(np.random.default_rng(1), SyntheticGazeConfig(duration_s=8.0))
    r = sr.recording
    nan = np.full(len(r), np.nan)
    no_left = dataclasses.replace(r, pupil_left_mm=nan, gaze_dir_left=np.full((len(r), 3), np.nan))
    write_g3_recording(root / "recordings" / "B9_ours_1", no_left)
    extra = [
        "B9,ours,1,recordings/B9_ours_1,,",  # no baseline for B9; left eye missing
        f"A1,ours,9,{lines[1].split(',')[3]},50,60",  # window outside the 12 s recording
        f"A1,ours,10,{lines[1].split(',')[3]},10,15",  # partly outside: clipped
        "A2,ours,9,recordings/does_not_exist,0,5",  # missing recording
        "A2,ours,11,recordings/A2_ours_1,5,2",  # stop before start
    ]
    bad = tmp_path / "trials.csv"
    bad.write_text("\n".join(lines + extra) + "\n")
    # recordings are relative to the table: point the table's folder at the study
    bad = root / "trials_with_problems.csv"
    bad.write_text("\n".join(lines + extra) + "\n")
    res = _run(["pupil", "--trials", str(bad), "--out", str(tmp_path / "out"), "--no-plot"])
    assert res.exit_code == 0, res.output + repr(res.exception)
    rows = _read(tmp_path / "out" / "pupil_trials.csv")
    assert len(rows) == 24 + len(extra)  # nothing silently dropped
    by = {(r["subject"], r["trial"]): r for r in rows}
    assert by[("B9", "1")]["status"] == "no_baseline" and by[("B9", "1")]["pd_left_mm"] == ""
    assert by[("B9", "1")]["pd_right_mm"] != "" and by[("B9", "1")]["pd_right_pct"] == ""
    assert "left eye" in by[("B9", "1")]["notes"]
    assert by[("A1", "9")]["status"] == "skipped" and "outside the recording" in by[("A1", "9")]["notes"]
    assert by[("A1", "10")]["status"] == "partial" and "clipped" in by[("A1", "10")]["notes"]
    assert by[("A2", "9")]["status"] == "skipped" and "not found" in by[("A2", "9")]["notes"]
    assert by[("A2", "11")]["status"] == "skipped" and "not after" in by[("A2", "11")]["notes"]
    assert sum(r["status"] == "ok" for r in rows) == 24
    rep = json.loads((tmp_path / "out" / "pupil_report.json").read_text())
    c = rep["counts"]
    assert c["trials_skipped"] == 3 and c["recording_lines_corrupt"] == 2 and c["recordings_not_loaded"] == 1
    assert c["trials_without_baseline"] == 1 and c["samples_missing_left"] > 0
    assert any("subject B9" in m and "no 'real-hand' trials" in m for m in rep["messages"])
    assert any("2 corrupt line(s)" in m for m in rep["messages"])
    err = res.stderr
    assert "skipped A1/ours/9" in err and "warning: " in err and "corrupt" in err
    assert "trials: 26 analysed, 3 skipped" in res.stdout


def test_trial_logger_csv_and_method_option(study, tmp_path):
    root, table, _ = study
    rows = [r.split(",") for r in table.read_text().splitlines()[1:]]
    log = tmp_path / "chrono_ours.csv"
    body = ["Trial,Subject,Object,Outcome,Total Time,Start,Stop,Folder"]
    for s, m, k, rec, _, _ in rows:
        if m == "ours":
            body.append(f'{k},{s},mug,success,12.0,1700000000.0,1700000012.0,"""{rec.split("/")[-1]}"""')
    log.write_text("\n".join(body) + "\n")
    res = _run(["pupil", "--trials", str(log), "--out", str(tmp_path / "o1"), "--no-plot"])
    assert res.exit_code != 0 and isinstance(res.exception, InputError) and "--method" in str(res.exception)
    res = _run(["pupil", "--trials", str(table), "--trials", str(log), "--method", "ours2",
                "--recordings", str(root / "recordings"), "--out", str(tmp_path / "o2"), "--no-plot"])
    assert res.exit_code == 0, res.output + repr(res.exception)
    out = _read(tmp_path / "o2" / "pupil_trials.csv")
    logged = [r for r in out if r["method"] == "ours2"]
    assert len(logged) == 8 and all(r["status"] == "ok" for r in logged)
    assert all(r["outcome"] == "success" and r["object"] == "mug" for r in logged)
    same = {(r["subject"], r["trial"]): r["pd_left_pct"] for r in out if r["method"] == "ours"}
    assert all(abs(float(r["pd_left_pct"]) - float(same[(r["subject"], r["trial"])])) < 0.5 for r in logged)


def test_nothing_analysable_is_an_error(tmp_path):
    t = tmp_path / "trials.csv"
    t.write_text("subject,method,trial,recording,start_s,stop_s\nA,real-hand,1,missing,,\n")
    res = _run(["pupil", "--trials", str(t), "--out", str(tmp_path / "out")])
    assert res.exit_code != 0 and isinstance(res.exception, InputError)
    assert (tmp_path / "out" / "pupil_trials.csv").is_file() and (tmp_path / "out" / "pupil_report.json").is_file()
    res = _run(["pupil", "--trials", str(t), "--out", str(tmp_path / "o"), "--edge-trim", "soon"])
    assert res.exit_code == 2 and "auto" in res.output


def test_group_is_registered_and_extensible():
    from byogg.cli.main import cli, main

    group = cli.get_command(click.Context(cli), "analyze")
    assert group is not None and "pupil" in group.commands
    res = CliRunner().invoke(cli, ["analyze", "pupil", "--help"])
    assert res.exit_code == 0 and "--baseline" in res.output and "--velocity-threshold-degps" in res.output
    assert main(["analyze", "pupil", "--trials", "/nonexistent/trials.csv", "--out", "/tmp/x"]) == 2


SHORT_FIXATIONS = {
    "real-hand": MethodProfile(pupil_factor=1.0, fixation_range_s=(0.25, 0.7)),
    "ours": MethodProfile(pupil_factor=1.04, fixation_range_s=(0.25, 0.7)),
    "cc-ssc": MethodProfile(pupil_factor=1.10, fixation_range_s=(0.06, 0.15)),
}


@pytest.fixture(scope="module")
def switching_study(tmp_path_factory):
    """One method switches gaze every ~0.1 s (60-150 ms fixations) and has a post-saccadic tail to trim."""
    root = tmp_path_factory.mktemp("switching")
    trials = make_synthetic_study(np.random.default_rng(3), subjects=("A1", "A2"), methods=SHORT_FIXATIONS,
                                  n_trials=3, base=SyntheticGazeConfig(duration_s=10.0, saccade_artefact_frac=0.3,
                                                                       saccade_artefact_tail_s=0.01))
    return root, write_synthetic_study(root, trials, fmt="g3"), study_truth_pct(trials)


def test_short_fixations_keep_their_trials_and_say_what_they_rest_on(switching_study, tmp_path):
    root, table, truth = switching_study
    res = _run(["pupil", "--trials", str(table), "--out", str(tmp_path / "out")])
    assert res.exit_code == 0, res.output + repr(res.exception)
    rows = _read(tmp_path / "out" / "pupil_trials.csv")
    assert len(rows) == 18 and all(r["pd_left_pct"] and r["pd_right_pct"] for r in rows)
    est = _means(rows)
    assert max(float(np.abs(est[k] - np.array(truth[k])).max()) for k in truth) < 1.0
    cc = [r for r in rows if r["method"] == "cc-ssc"]
    # 40 ms wanted after onsets: the 60 and 70 ms fixations keep half of their samples, the others get it all
    assert all(0 < int(r["n_fixations_trim_bounded"]) < 0.5 * int(r["n_fixations"]) for r in cc)
    assert all(0.03 < float(r["edge_trim_start_s"]) < 0.04 and r["edge_trim_end_s"] == "0" for r in cc)
    long = [r for r in rows if r["method"] != "cc-ssc"]  # a blink may split one into shorter pieces
    assert all(int(r["n_fixations_trim_bounded"]) <= 2 and float(r["edge_trim_start_s"]) == pytest.approx(0.04, abs=1e-3)
               for r in long)
    summ = _read(tmp_path / "out" / "pupil_summary.csv")
    assert all(r["n_trials_in_table"] == "3" and r["n_without_value"] == "0" and r["trials"] == "1 2 3" for r in summ)
    stats = _read(tmp_path / "out" / "pupil_stats.csv")
    assert all(r["trials_a"] == "1 2 3" and r["trials_b"] == "1 2 3" and not r["note"] for r in stats)
    assert "A1           cc-ssc             3/3" in res.stdout
    assert "have no value" not in res.stderr


def test_a_condition_without_values_is_explained_and_warned_about_last(switching_study, tmp_path):
    root, table, _ = switching_study
    lines = table.read_text().splitlines()
    # A2's cc-ssc trial 3 points at a recording that is not there
    lines = [ln.replace("A2_cc-ssc_3", "A2_cc-ssc_missing") for ln in lines]
    t2 = root / "trials_one_missing.csv"
    t2.write_text("\n".join(lines) + "\n")
    # a nearly unbounded 150 ms trim and 150 usable samples needed: the short fixations cannot give them
    res = _run(["pupil", "--trials", str(t2), "--out", str(tmp_path / "out"), "--edge-trim", "0.15",
                "--max-edge-trim-frac", "0.99", "--min-fixation-samples-kept", "1", "--min-samples", "150"])
    assert res.exit_code == 0, res.output + repr(res.exception)
    rows = {(r["subject"], r["method"], r["trial"]): r for r in _read(tmp_path / "out" / "pupil_trials.csv")}
    r = rows[("A1", "cc-ssc", "1")]
    assert r["status"] == "no_value" and r["no_value_reason_left"] == "edge_trim" and "most lost to edge trim" in r["notes"]
    assert rows[("A2", "cc-ssc", "3")]["status"] == "skipped"
    summ = {(r["subject"], r["method"], r["eye"]): r for r in _read(tmp_path / "out" / "pupil_summary.csv")}
    s = summ[("A2", "cc-ssc", "left")]
    assert (s["n_trials"], s["n_trials_in_table"], s["n_without_value"]) == ("0", "3", "3")
    assert s["why_without_value"].startswith("2 edge_trim; 1 skipped: ") and "not found" in s["why_without_value"]
    assert summ[("A1", "ours", "left")]["trials"] == "1 2 3"
    stats = _read(tmp_path / "out" / "pupil_stats.csv")
    st = next(r for r in stats if r["subject"] == "A1" and r["method_b"] == "ours" and r["eye"] == "left")
    assert st["trials_b"] == "1 2 3" and st["n_b"] == "3"
    st = next(r for r in stats if r["subject"] == "A1" and r["method_b"] == "cc-ssc" and r["eye"] == "left")
    assert st["n_b"] == "0" and st["trials_b"] == "" and "no trial values" in st["note"]
    assert "A2           cc-ssc             0/3" in res.stdout
    err = res.stderr.strip().splitlines()
    assert err[-2].startswith("warning: A1/cc-ssc: 3 of 3 trials have no value (3 edge_trim); its numbers rest on no trial")
    assert err[-1].startswith("warning: A2/cc-ssc: 3 of 3 trials have no value (2 edge_trim; 1 skipped: ")
    rep = json.loads((tmp_path / "out" / "pupil_report.json").read_text())
    assert len(rep["condition_warnings"]) == 2 and rep["config"]["max_edge_trim_frac"] == 0.99
