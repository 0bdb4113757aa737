"""``analyze trials`` keeps different runs apart (labels) and compares runs of the same trial plan trial by trial
(the paired comparison, exact McNemar test)."""

from __future__ import annotations

import csv
import math

import pytest
from click.testing import CliRunner

from byogg.cli.main import cli
from byogg.eval.trials import analyze_trials, label_runs, paired_comparison, read_trials

OBJECTS = ("mug", "baseball", "small_box")


def _run(
    path, *, seed=0, method="byogg", depth="sensor", grasps="antipodal", held=(), times=None, n=12, second=()
):
    """A byogg-format trials.csv of ``n`` trials (the same plan for a seed); trials in ``held`` succeed, those in
    ``second`` with their second attempt."""
    path.parent.mkdir(parents=True, exist_ok=True)
    with path.open("w", newline="") as f:
        w = csv.writer(f)
        w.writerow(
            ["trial", "subject", "object", "method", "outcome", "total_time_s", "start_s", "stop_s"]
            + ["failure_reason", "depth", "grasps", "odometry", "seed", "attempts"]
        )
        for k in range(1, n + 1):
            ok = k in held
            t = (times or {}).get(k, 5.0 + k) if ok else 9.0
            subj, obj = f"S{(k - 1) // 4 + 1}", OBJECTS[(k + seed) % 3]
            comps = (depth, grasps, "anchored") if method == "byogg" else ("", "", "")
            w.writerow(
                [k, subj, obj, method, "success" if ok else "fail", t, 0.5, 0.5 + t, "" if ok else "judge"]
                + [*comps, seed, 2 if (k in second or not ok) else 1]
            )
    return path


def test_paired_counts_and_exact_mcnemar(tmp_path):
    a = _run(tmp_path / "a" / "trials.csv", held=range(1, 11))
    b = _run(
        tmp_path / "b" / "trials.csv", held=[*range(1, 6), 11, 12], times={k: 4.0 + k for k in range(1, 6)}
    )
    trials = label_runs(read_trials(a) + read_trials(b))
    assert {t.method for t in trials} == {"byogg (sensor) [a]", "byogg (sensor) [b]"}
    (r,) = paired_comparison(trials)
    assert (r["a"], r["b"], r["n_trials"]) == ("byogg (sensor) [a]", "byogg (sensor) [b]", 12)
    assert (r["a_successes"], r["b_successes"], r["only_a"], r["only_b"], r["n_both"]) == (10, 7, 5, 2, 5)
    # exact two-sided binomial test of 2 of 7 discordant trials: 2 * (1 + 7 + 21) / 2**7
    assert r["mcnemar_p"] == pytest.approx(2 * 29 / 128)
    assert r["agt_diff_median_s"] == pytest.approx(-1.0)  # every trial both held: B 1 s faster


def test_only_the_same_seed_and_plan_are_paired(tmp_path):
    a = read_trials(_run(tmp_path / "a" / "trials.csv", held=range(1, 7)))
    other_seed = read_trials(_run(tmp_path / "s1" / "trials.csv", seed=1, held=range(1, 7)))
    fewer = read_trials(_run(tmp_path / "short" / "trials.csv", held=range(1, 7), n=8))
    assert paired_comparison(label_runs(a + other_seed)) == []
    assert paired_comparison(label_runs(a + fewer)) == []
    # one file holding the same trials twice (two runs concatenated) is not a run of the plan
    assert paired_comparison(label_runs(a + a + read_trials(_run(tmp_path / "b" / "trials.csv")))) == []


def test_labels_name_the_component_that_differs(tmp_path):
    a = read_trials(_run(tmp_path / "a" / "trials.csv"))
    g = read_trials(_run(tmp_path / "g" / "trials.csv", grasps="my_grasps"))
    ssc = read_trials(_run(tmp_path / "c" / "trials.csv", method="cc-ssc"))
    labels = {t.method for t in label_runs(a + g + ssc)}
    assert labels == {"byogg (sensor, antipodal)", "byogg (sensor, my_grasps)", "cc-ssc"}
    assert {t.method for t in label_runs(a + ssc)} == {"byogg (sensor)", "cc-ssc"}  # nothing to tell apart


def test_cli_writes_the_paired_table(tmp_path):
    a = _run(tmp_path / "a" / "trials.csv", held=range(1, 11))
    b = _run(tmp_path / "b" / "trials.csv", held=range(1, 4))
    r = CliRunner().invoke(
        cli, ["analyze", "trials", str(a), str(b), "--out", str(tmp_path / "an"), "--no-plot"]
    )
    assert r.exit_code == 0, r.output
    assert "| byogg (sensor) [a] | byogg (sensor) [b] | 12 | 10 / 3 | 7 / 0 |" in r.output
    rows = list(csv.DictReader((tmp_path / "an" / "paired.csv").open()))
    assert len(rows) == 1 and float(rows[0]["mcnemar_p"]) == pytest.approx(2 / 128, abs=1e-4)
    res = analyze_trials([a], tmp_path / "one", plot=False)
    assert res.paired == [] and "paired_csv" not in res.files and math.isfinite(res.summary[0]["gsr_mean"])


def test_summary_gives_the_first_attempts_gsr(tmp_path):
    a = _run(tmp_path / "a" / "trials.csv", held=range(1, 10), second=(2, 3, 4))  # 9 of 12 held, 6 at once
    res = analyze_trials([a], tmp_path / "an", plot=False)
    (row,) = res.summary
    assert row["gsr_overall"] == pytest.approx(9 / 12) and row["gsr_first_attempt"] == pytest.approx(6 / 12)
    assert "| GSR, first attempt |" in (tmp_path / "an" / "summary.md").read_text()
    logger = tmp_path / "log.csv"
    logger.write_text(
        "Trial,Subject,Object,Outcome,Total Time,Start,Stop,Folder\n1,A1,mug,success,20.5,0,20.5,r\n"
    )
    (row,) = analyze_trials([logger], tmp_path / "an2", method="B-SSC", plot=False).summary
    assert math.isnan(row["gsr_first_attempt"])  # the trial logger does not say
