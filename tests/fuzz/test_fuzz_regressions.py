"""One deterministic case for each bug the reader fuzzing found (each escaped as a traceback, a message of
several lines, a message not naming the file, or a wrong count, before its fix)."""

from __future__ import annotations

import gzip
import json

import numpy as np
import pytest
from test_fuzz_gaze import VALID as GAZE
from test_fuzz_sequence import valid_files
from test_fuzz_weights import onnx_model

from byogg.cogload.pupil.results import TrialSpec
from byogg.depth.tiny import TinyDepth, TinyDepthConfig
from byogg.errors import ConfigError, InputError, SequenceError, UnknownComponentError, WeightsError
from byogg.eval.trials import read_trials
from byogg.io.pupil_csv import read_pupil_csv, read_trial_table, write_trial_table
from byogg.io.sequence import open_sequence
from byogg.io.tobii import read_prolab_tsv
from byogg.io.trajectory import read_tum
from byogg.run.config import load_run_config
from byogg.sim.trials.config import load_study_config


@pytest.fixture
def seq(tmp_path):
    for rel, data in valid_files(np.random.default_rng(0)).items():
        (tmp_path / rel).parent.mkdir(parents=True, exist_ok=True)
        (tmp_path / rel).write_bytes(data)
    return tmp_path


@pytest.mark.parametrize("meta, match", [
    (b'{"fps": 30, "note": "\xff\xfe"}', r"meta\.json: not UTF-8"),
    (b"[" * 100_000 + b"]" * 100_000, r"meta\.json: JSON nested too deeply"),
    (b'{"fps": "thirty"}', r"meta\.json: field 'fps' must be a positive number, got 'thirty'"),
    (b'{"fps": [30]}', r"meta\.json: field 'fps' must be a positive number"),
    (b'{"fps": 1' + b"0" * 400 + b"}", r"meta\.json: field 'fps' must be a positive number"),
    (b'{"timestamps": [0, 1' + b"0" * 400 + b", 2]}", r"meta\.json: field 'timestamps' must be times in seconds"),
])
def test_a_damaged_meta_json_is_one_sequence_error_naming_it(seq, meta, match):
    (seq / "meta.json").write_bytes(meta)
    with pytest.raises(SequenceError, match=match):
        open_sequence(seq)


def test_a_quaternion_whose_squared_norm_overflows_reads_as_its_rotation(tmp_path):
    (tmp_path / "poses.txt").write_text("0 0 0 0 1e200 0 0 0\n")
    _, T = read_tum(tmp_path / "poses.txt")
    np.testing.assert_allclose(T[0, :3, :3], np.diag([1.0, -1.0, -1.0]), atol=1e-12)  # 180 deg about x


def test_a_config_file_not_utf8_is_one_config_error_naming_it(tmp_path):
    (tmp_path / "c.toml").write_bytes(b"[pipeline]\nseed = 1 # \xff\n")
    with pytest.raises(ConfigError, match=r"c\.toml: not UTF-8 text"):
        load_run_config(tmp_path / "c.toml")


def test_errors_of_a_config_file_other_than_config_errors_name_the_file(tmp_path):
    (tmp_path / "c.toml").write_text('[pipeline.depth]\nname = "nope"\n')
    with pytest.raises(UnknownComponentError, match=r"c\.toml: unknown depth component 'nope'"):
        load_study_config(tmp_path / "c.toml")


@pytest.mark.parametrize("value, kind", [('"wide"', "a number"), ("[1, 2]", "a number"), ("true", "a number")])
def test_a_config_value_of_the_wrong_kind_is_one_config_error_naming_the_field(tmp_path, value, kind):
    (tmp_path / "c.toml").write_text(f"[pipeline.grasps]\nname = \"antipodal\"\n[pipeline.grasps.params]\n"
                                     f"gripper = {{ max_width_m = {value} }}\n")
    with pytest.raises(ConfigError, match=rf"c\.toml: \[pipeline\.grasps\]: gripper\.max_width_m: expected {kind}"):
        load_run_config(tmp_path / "c.toml")


def test_a_config_key_holding_a_line_break_gives_a_one_line_error(tmp_path):
    (tmp_path / "c.toml").write_text('"a\\nb" = 1\n')
    with pytest.raises(ConfigError) as exc:
        load_run_config(tmp_path / "c.toml")
    assert "\n" not in str(exc.value) and "c.toml" in str(exc.value)


def test_a_csv_field_over_the_csv_field_limit_is_one_input_error_naming_the_file(tmp_path):
    (tmp_path / "rec.csv").write_text("t_s,pd_left_mm\n0," + "9" * 200_000 + "\n")
    with pytest.raises(InputError, match=r"rec\.csv:2: not a CSV row \(field larger than field limit"):
        read_pupil_csv(tmp_path / "rec.csv")
    (tmp_path / "rec.tsv").write_text("Recording timestamp\t" + "9" * 200_000 + "\n")
    with pytest.raises(InputError, match=r"rec\.tsv:1: not a CSV row"):
        read_prolab_tsv(tmp_path / "rec.tsv")
    (tmp_path / "trials.csv").write_text("trial,outcome\n1," + "9" * 200_000 + "\n")
    with pytest.raises(InputError, match=r"trials\.csv:2: not a CSV row"):
        read_trials(tmp_path / "trials.csv")


def test_a_trials_csv_not_utf8_is_one_input_error(tmp_path):
    (tmp_path / "trials.csv").write_bytes(b"trial,\xff\n")
    with pytest.raises(InputError, match=r"trials\.csv: not UTF-8 text"):
        read_trials(tmp_path / "trials.csv")


def test_a_header_cell_holding_a_line_break_gives_one_line_errors(tmp_path):
    (tmp_path / "t.csv").write_text('trial,"subject\nx",object\n1,2,3\n')
    for read in (read_trials, read_trial_table):
        with pytest.raises(InputError) as exc:
            read(tmp_path / "t.csv")
        assert "\n" not in str(exc.value) and "t.csv" in str(exc.value)


def test_a_pro_lab_export_with_a_repeated_row_counts_the_samples_it_kept(tmp_path):
    text = GAZE["tsv"]["rec.tsv"].decode()
    lines = text.splitlines()
    (tmp_path / "rec.tsv").write_text("\n".join([*lines[:5], lines[4], *lines[5:]]) + "\n")
    rec = read_prolab_tsv(tmp_path / "rec.tsv", recording_name="R1")
    assert rec.report.n_samples == len(rec.t_s) and rec.report.n_out_of_order == 1


def test_a_trial_table_row_whose_recording_holds_a_nul_byte_is_skipped_with_its_reason(tmp_path):
    write_trial_table(tmp_path / "t.csv", [TrialSpec(subject="S", method="m", trial="1", recording="a.csv"),
                                           TrialSpec(subject="S", method="m", trial="2", recording="b.csv")])
    (tmp_path / "t.csv").write_text((tmp_path / "t.csv").read_text().replace("b.csv", "b\0.csv"))
    specs, skipped, _ = read_trial_table(tmp_path / "t.csv")
    assert [s.trial for s in specs] == ["1"] and "NUL byte" in skipped[0].reason


def test_the_g3_sample_file_is_gzip(tmp_path):  # the gaze fuzz damages the stream inside and outside the gzip
    assert json.loads(gzip.decompress(GAZE["g3"]["gazedata.gz"]).splitlines()[0])["type"] == "gaze"


@pytest.mark.parametrize("data, match", [
    (onnx_model(meta="64 48").replace(b"64 48", b"\xe9\xe9\xe9\xe9\xe9"), r"w\.onnx: the model's metadata is not UTF-8"),
    (onnx_model(meta="99999 48"), r"w\.onnx: input_size_wh metadata 99999x48; expected 32x32 to 4096x4096"),
], ids=["not-utf8", "huge"])
def test_an_onnx_model_with_damaged_metadata_is_one_weights_error(tmp_path, data, match):
    (tmp_path / "w.onnx").write_bytes(data)
    with pytest.raises(WeightsError, match=match):
        TinyDepth(TinyDepthConfig(weights=str(tmp_path / "w.onnx"), threads=1))


def test_a_study_config_array_of_the_wrong_form_is_one_config_error_naming_the_field(tmp_path):
    (tmp_path / "s.toml").write_text('[trial.hand]\nfinger_knots = [""]\n')  # pairs (command, angle) expected
    with pytest.raises(ConfigError, match=r"s\.toml: trial\.hand\.finger_knots: expected an array of the form "
                                          r"tuple\[tuple\[float,float\],\.\.\.\]"):
        load_study_config(tmp_path / "s.toml")
