"""Cells of the CSV tables: reading a table with any separator, parsing and formatting values."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

from byogg.errors import InputError
from byogg.io.trials_csv import parse_csv_rows

MISSING = {"", "nan", "na", "n/a", "none", "null", "-"}
"""Cells that mean "no value" (compared in lower case)."""
TRUE = {"1", "true", "yes", "y", "t", "fixation"}
FALSE = {"0", "false", "no", "n", "f", "saccade", "unclassified", "eyesnotfound"}


def _sniff(text: str) -> str:
    first = text.splitlines()[0] if text else ""
    if "\t" in first and "," not in first:
        return "\t"
    if ";" in first and "," not in first:
        return ";"
    return ","


def read_table(path: Path) -> tuple[list[str], list[tuple[int, list[str]]]]:
    """(header, [(line number, cells)] of the non-empty rows) of a ``,``, ``;`` or tab separated file.

    A line break inside a quoted header cell is kept as the two characters ``\\n`` (a header names columns;
    the messages that show it stay one line)."""
    if not path.is_file():
        raise InputError(f"{path}: file not found")
    text = path.read_bytes().decode("utf-8-sig", errors="replace")
    if not text.strip():
        raise InputError(f"{path}: empty file")
    rows = parse_csv_rows(text, path, delimiter=_sniff(text))
    header = [h.strip().replace("\r", "\\r").replace("\n", "\\n") for h in rows[0]]  # one line in messages
    body = [(i, r) for i, r in enumerate(rows[1:], 2) if r and any(x.strip() for x in r)]
    return header, body


def parse_float(s: str) -> float:
    """A number cell (a decimal comma is accepted); NaN for a missing value; ValueError otherwise."""
    s = s.strip()
    if s.lower() in MISSING:
        return math.nan
    if "," in s and "." not in s:
        s = s.replace(",", ".")
    return float(s)


def fmt(v: Any, nd: int = 6) -> str:
    """A cell: empty for None and non-finite floats, 1/0 for bools, floats with up to ``nd`` decimals."""
    if v is None:
        return ""
    if isinstance(v, (bool, np.bool_)):
        return "1" if v else "0"
    if isinstance(v, (int, np.integer)):
        return str(int(v))
    if isinstance(v, (float, np.floating)):
        return f"{float(v):.{nd}f}".rstrip("0").rstrip(".") if math.isfinite(v) else ""
    return str(v)
