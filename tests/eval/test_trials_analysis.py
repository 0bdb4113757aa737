"""``analyze trials``: byogg's trials.csv and the authors' trial-logger CSV go through the same analysis."""

from __future__ import annotations

import csv
import math

import pytest

from byogg.errors import InputError
from byogg.eval.trials import analyze_trials, group_stats, read_trials, summary_table


def _byogg_csv(path, method, rows):
    with path.open("w", newline="") as f:
        w = csv.writer(f)
        w.writerow(
            [
                "trial",
                "subject",
                "object",
                "method",
                "outcome",
                "total_time_s",
                "start_s",
                "stop_s",
                "failure_reason",
            ]
        )
        for i, (subj, obj, ok, t) in enumerate(rows, 1):
            w.writerow(
                [
                    i,
                    subj,
                    obj,
                    method,
                    "success" if ok else "fail",
                    t,
                    1.0,
                    1.0 + t,
                    "" if ok else "judge: slipped",
                ]
            )
    return path


def _authors_csv(path):
    path.write_text(
        "Trial,Subject,Object,Outcome,Total Time,Start,Stop,Folder\n"
        "1,A1,mustard,success,20.5,100.0,120.5,rec1\n"
        "2,A1,mustard,fail,30.0,130.0,160.0,rec2\n"
        "3,A1,mug,success,,200.0,215.0,rec3\n"
        "4,A2,mug,success,12.0,10.0,22.0,rec4\n"
    )
    return path


def test_reads_both_formats(tmp_path):
    a = read_trials(_authors_csv(tmp_path / "log.csv"), method="B-SSC")
    assert [t.method for t in a] == ["B-SSC"] * 4
    assert [t.success for t in a] == [True, False, True, True]
    assert a[2].total_time_s == pytest.approx(15.0)  # Stop - Start when Total Time is empty
    b = read_trials(_byogg_csv(tmp_path / "t.csv", "byogg", [("S1", "mug", True, 5.0)]))
    assert b[0].method == "byogg" and b[0].total_time_s == 5.0


def test_stats_are_right(tmp_path):
    t = read_trials(
        _byogg_csv(
            tmp_path / "t.csv",
            "byogg",
            [
                ("S1", "mug", True, 4.0),
                ("S1", "mug", False, 9.0),
                ("S2", "mug", True, 6.0),
                ("S2", "box", True, 8.0),
            ],
        )
    )
    po = group_stats(t, "object")
    assert po[("mug", "byogg")]["gsr"] == pytest.approx(2 / 3)
    assert po[("mug", "byogg")]["agt_mean"] == pytest.approx(5.0)  # successes only
    assert po[("mug", "byogg")]["agt_std"] == pytest.approx(1.0)
    s = summary_table(t)[0]
    assert s["gsr_overall"] == pytest.approx(0.75)
    # cells: S1|mug 0.5, S2|mug 1, S2|box 1
    assert s["gsr_mean"] == pytest.approx((0.5 + 1 + 1) / 3)
    assert s["agt_mean_s"] == pytest.approx(6.0)


def test_analyze_writes_table_and_figure(tmp_path):
    f1 = _byogg_csv(tmp_path / "a.csv", "byogg", [("S1", "mug", True, 4.0), ("S1", "baseball", False, 9.0)])
    f2 = _authors_csv(tmp_path / "log.csv")
    res = analyze_trials([f1], tmp_path / "out1")
    res2 = analyze_trials([f2], tmp_path / "out2", method="CC-SSC")
    md = (tmp_path / "out1" / "summary.md").read_text()
    assert "| byogg | 2 |" in md
    assert "CC-SSC" in (tmp_path / "out2" / "summary.md").read_text()
    assert res.files["figure"].stat().st_size > 1000 and res2.files["figure"].exists()
    rows = list(csv.DictReader((tmp_path / "out2" / "per_subject.csv").open()))
    a1 = [r for r in rows if r["subject"] == "A1"][0]
    assert float(a1["gsr"]) == pytest.approx(2 / 3, abs=1e-3)
    assert math.isclose(float(a1["agt_mean_s"]), (20.5 + 15.0) / 2, abs_tol=1e-3)


def test_bad_inputs(tmp_path):
    p = tmp_path / "x.csv"
    p.write_text("a,b\n1,2\n")
    with pytest.raises(InputError, match="header"):
        read_trials(p)
    q = _byogg_csv(tmp_path / "y.csv", "m", [("S1", "mug", True, 1.0)])
    q.write_text(q.read_text().replace("success", "maybe"))
    with pytest.raises(InputError, match="outcome"):
        read_trials(q)
    r = tmp_path / "z.csv"
    r.write_text("trial,subject,object,method,outcome,total_time_s,start_s,stop_s\n1,S1,mug\n")
    with pytest.raises(InputError, match="z.csv:2: 3 fields"):
        read_trials(r)


def test_cli_analyze_trials(tmp_path):
    from byogg.cli.main import main

    f = _authors_csv(tmp_path / "log.csv")
    assert (
        main(["analyze", "trials", str(f), "--out", str(tmp_path / "o"), "--method", "B-SSC", "--no-plot"])
        == 0
    )
    assert (tmp_path / "o" / "summary.csv").exists()
    assert main(["analyze", "trials", str(tmp_path / "missing.csv"), "--out", str(tmp_path / "o2")]) == 2
