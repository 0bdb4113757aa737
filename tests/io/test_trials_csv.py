"""The trials.csv file: its columns in order, how rows are written, and reading the table back."""

from __future__ import annotations

import math

import pytest

from byogg.errors import InputError
from byogg.io.trials_csv import (
    ALL_COLUMNS,
    EXTRA_COLUMNS,
    TRIALS_CSV_COLUMNS,
    read_csv_table,
    write_trials_csv,
)


def _row(trial: int, **kw) -> dict:
    row = {c: "" for c in ALL_COLUMNS}
    row.update(
        trial=trial, subject="S1", object="mug", method="b-ssc", outcome="success", total_time_s=7.93201
    )
    row.update(start_s=1.612, stop_s=math.nan, attempts=1, wall_s=0.123456, **kw)
    return row


def test_the_columns_are_the_contract():
    assert TRIALS_CSV_COLUMNS == (
        "trial",
        "subject",
        "object",
        "method",
        "outcome",
        "total_time_s",
        "start_s",
        "stop_s",
    )
    assert (
        ALL_COLUMNS == TRIALS_CSV_COLUMNS + EXTRA_COLUMNS and len(set(ALL_COLUMNS)) == len(ALL_COLUMNS) == 37
    )
    assert EXTRA_COLUMNS[0] == "failure_reason" and EXTRA_COLUMNS[-1] == "wall_s"


def test_rows_are_written_in_order_with_four_decimals(tmp_path):
    path = write_trials_csv(tmp_path / "sub" / "trials.csv", [_row(2), _row(1, contacts="palm;thumb")])
    text = path.read_text()
    assert text.splitlines()[0] == ",".join(ALL_COLUMNS) and text.endswith("\n") and "\r" not in text
    header, rows = read_csv_table(path)
    assert header == list(ALL_COLUMNS) and [r[0] for r in rows] == ["2", "1"]  # the order given
    got = dict(zip(header, rows[1], strict=True))
    assert (got["total_time_s"], got["start_s"], got["stop_s"], got["wall_s"]) == (
        "7.9320",
        "1.6120",
        "",
        "0.1235",
    )
    assert got["attempts"] == "1" and got["contacts"] == "palm;thumb"


def test_a_row_without_a_column_is_an_error(tmp_path):
    row = _row(1)
    del row["searches"]
    with pytest.raises(KeyError, match="searches"):
        write_trials_csv(tmp_path / "t.csv", [row])


def test_reading_skips_a_bom_and_names_bad_files(tmp_path):
    p = tmp_path / "t.csv"
    p.write_text("\ufeffTrial,Subject\n1,S1\n", encoding="utf-8")
    assert read_csv_table(p) == (["Trial", "Subject"], [["1", "S1"]])
    (tmp_path / "empty.csv").write_text("")
    with pytest.raises(InputError, match="empty file"):
        read_csv_table(tmp_path / "empty.csv")
    with pytest.raises(InputError, match="cannot read"):
        read_csv_table(tmp_path / "none.csv")
