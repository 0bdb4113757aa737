import numpy as np
import pytest

from byogg.cogload.recording import GazeRecording, direction_from_angles
from byogg.errors import InputError
from byogg.io.pupil_csv import read_pupil_csv, read_trial_table, write_pupil_csv, write_trial_table


def _rec(n=30, fix=None):
    t = np.arange(n) / 100.0
    d = direction_from_angles(np.linspace(0, 2, n), np.zeros(n))
    pl = np.linspace(3.0, 3.3, n)
    pl[4] = np.nan
    return GazeRecording(t_s=t, pupil_left_mm=pl, pupil_right_mm=pl + 0.1, gaze_dir_left=d, gaze_dir_right=d,
                         fixation=fix)


def test_csv_round_trip(tmp_path):
    rec = _rec(fix=np.arange(30) % 3 > 0)
    p = write_pupil_csv(tmp_path / "r.csv", rec)
    assert p.read_text().splitlines()[0].startswith("t_s,pd_left_mm,pd_right_mm,gaze_dir_left_x")
    back = read_pupil_csv(p)
    np.testing.assert_allclose(back.t_s, rec.t_s)
    assert np.isnan(back.pupil_left_mm[4]) and back.pupil_left_mm[5] == pytest.approx(rec.pupil_left_mm[5])
    np.testing.assert_allclose(back.gaze_dir_left, rec.gaze_dir_left, atol=1e-6)
    np.testing.assert_array_equal(back.fixation, rec.fixation)
    assert back.format == "csv" and back.report.n_corrupt == 0


def test_csv_aliases_angles_flags_and_bad_rows(tmp_path):
    p = tmp_path / "r.csv"
    p.write_text(
        "T_MS;pd_left_mm;pd_right_mm;gaze_x_deg;gaze_y_deg;Fixation\n"
        "0;3,1;3,2;0;0;true\n"
        "10;3.1;;1;0;FALSE\n"
        "20;nan;3.2;2;0;yes\n"
        "20;3.0;3.0;2;0;1\n"  # repeated time: dropped
        "30;abc;3.2;2;0;1\n"  # not a number: corrupt
        "40;3.1;3.2;2;0;maybe\n"  # bad flag: corrupt
        "50;-1;3.2;2;0;0\n"  # -1: missing
    )
    r = read_pupil_csv(p)
    np.testing.assert_allclose(r.t_s, [0.0, 0.01, 0.02, 0.05])
    assert r.pupil_left_mm[0] == pytest.approx(3.1) and np.isnan(r.pupil_right_mm[1])
    assert np.isnan(r.pupil_left_mm[2]) and np.isnan(r.pupil_left_mm[3])
    assert r.fixation.tolist() == [True, False, True, False]
    assert r.report.n_corrupt == 2 and r.report.n_out_of_order == 1
    np.testing.assert_allclose(r.gaze_dir_combined[1], direction_from_angles(np.array([1.0]), np.array([0.0]))[0])
    assert r.has_gaze_direction


def test_csv_errors(tmp_path):
    p = tmp_path / "r.csv"
    p.write_text("time,pd_left_mm\n0,3\n")
    with pytest.raises(InputError, match="t_s"):
        read_pupil_csv(p)
    p.write_text("t_s,x\n0,3\n")
    with pytest.raises(InputError, match="pd_left_mm"):
        read_pupil_csv(p)
    p.write_text("t_s,pd_left_mm\nx,3\n")
    with pytest.raises(InputError, match="no valid rows"):
        read_pupil_csv(p)
    with pytest.raises(InputError, match="not found"):
        read_pupil_csv(tmp_path / "nope.csv")


def test_byogg_trial_table(tmp_path):
    (tmp_path / "recs").mkdir()
    p = tmp_path / "trials.csv"
    p.write_text(
        "subject,method,trial,recording,start_s,stop_s,object,outcome\n"
        "A1,real-hand,1,recs/r1,0,10,mug,success\n"
        "A1,ours,1,recs/r2,,,mug,fail\n"
        "A1,ours,2,recs/r3#Rec 2,5,2,mug,success\n"  # stop before start
        "A1,ours,3,recs/r4,x,2,mug,success\n"  # not a number
        ",ours,4,recs/r4,1,2,mug,success\n"  # no subject
        "A1,ours,1,recs/r2,1,2,mug,success\n"  # duplicate
    )
    specs, skipped, msgs = read_trial_table(p)
    assert [(s.subject, s.method, s.trial) for s in specs] == [("A1", "real-hand", "1"), ("A1", "ours", "1"),
                                                             ("A1", "ours", "1")]
    assert specs[0].recording == str((tmp_path / "recs/r1").resolve()) and specs[0].stop_s == 10.0
    assert specs[1].start_s is None and specs[1].extra == {"object": "mug", "outcome": "fail"}
    assert len(skipped) == 3
    assert "not after" in skipped[0].reason and skipped[0].spec.recording.endswith("#Rec 2")
    assert "not numbers" in skipped[1].reason and "empty subject" in skipped[2].reason
    assert skipped[0].reason.startswith("trials.csv:4")
    assert any("also at trials.csv:3" in m for m in msgs)
    # round trip through the writer (relative paths)
    q = write_trial_table(tmp_path / "again.csv", specs)
    again, _, _ = read_trial_table(q)
    assert [s.recording for s in again] == [s.recording for s in specs]


def test_skipped_row_keeps_the_window_values_it_parsed(tmp_path):
    """A row whose stop_s is not a number is skipped with the start_s that did parse (shown in pupil_trials.csv)."""
    p = tmp_path / "trials.csv"
    p.write_text(
        "subject,method,trial,recording,start_s,stop_s\n"
        "A1,ours,1,r1,1.5,abc\n"  # stop is not a number
        "A1,ours,2,r2,2.5,inf\n"  # stop is not finite
    )
    specs, skipped, _ = read_trial_table(p)
    assert specs == [] and [s.spec.trial for s in skipped] == ["1", "2"]
    assert all("not numbers" in s.reason for s in skipped)
    assert skipped[0].spec.start_s == 1.5 and skipped[0].spec.stop_s is None
    assert skipped[1].spec.start_s == 2.5 and skipped[1].spec.stop_s == float("inf")


def test_trial_logger_csv(tmp_path):
    p = tmp_path / "chrono.csv"
    p.write_text(
        "Trial,Subject,Object,Outcome,Total Time,Start,Stop,Folder\n"
        '1,A2,mug,success,12.5,1700000000.0,1700000012.5,"""20231114T101010Z"""\n'
        "2,A2,spray,fail,600.2,1700000100.0,1700000700.2\n"  # the auto-fail row: 7 fields, no folder
        "3,A2,box,success,,1700000800.0,1700000810.0,20231114T103000Z\n"
    )
    with pytest.raises(InputError, match="--method"):
        read_trial_table(p)
    specs, skipped, _ = read_trial_table(p, method="cc-ssc", recordings_dir=tmp_path / "sd")
    assert [s.trial for s in specs] == ["1", "3"] and all(s.method == "cc-ssc" for s in specs)
    assert specs[0].recording == str((tmp_path / "sd" / "20231114T101010Z").resolve())
    assert specs[0].start_s is None and specs[0].stop_s == 12.5
    assert specs[1].stop_s == pytest.approx(10.0)  # Stop - Start when Total Time is empty
    assert specs[0].extra["outcome"] == "success" and specs[0].extra["object"] == "mug"
    assert "no recording folder" in skipped[0].reason and skipped[0].spec.trial == "2"
    # a Method column is used when present
    p2 = tmp_path / "chrono2.csv"
    p2.write_text("Trial,Subject,Object,Outcome,Total Time,Start,Stop,Folder,Method\n1,A2,mug,success,3,0,3,f1,ours\n")
    specs2, _, _ = read_trial_table(p2)
    assert specs2[0].method == "ours" and specs2[0].recording.endswith("f1")


def test_not_a_trial_table(tmp_path):
    p = tmp_path / "x.csv"
    p.write_text("a,b\n1,2\n")
    with pytest.raises(InputError, match="not a trial table"):
        read_trial_table(p)
