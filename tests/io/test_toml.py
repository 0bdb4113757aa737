"""byogg.io.toml: dotted overrides, dataclasses to tables, the written text reads back the same."""

from __future__ import annotations

from dataclasses import dataclass, field
from enum import Enum
from pathlib import Path

import numpy as np
import pytest
import tomllib

from byogg.errors import ConfigError
from byogg.io.toml import apply_overrides, parse_override, read_toml, to_table, toml_text, write_toml


class Mode(Enum):
    FAST = "fast"


@dataclass(frozen=True)
class Inner:
    width_m: float = 0.08
    pair: tuple[float, float] = (0.2, 2.0)


@dataclass(frozen=True)
class Outer:
    name: str = "antipodal"
    inner: Inner = field(default_factory=Inner)
    mode: Mode = Mode.FAST
    weights: str | None = None
    path: Path = Path("a/b.onnx")
    K: np.ndarray = field(default_factory=lambda: np.eye(2))


def test_parse_override_values_and_bare_words() -> None:
    assert parse_override("a.b=3") == (("a", "b"), 3)
    assert parse_override("a.b = 0.05") == (("a", "b"), 0.05)
    assert parse_override("a=true") == (("a",), True)
    assert parse_override("a=[1, 2]") == (("a",), [1, 2])
    assert parse_override('a="x y"') == (("a",), "x y")
    assert parse_override("trial.retry.byogg=rewrap") == (("trial", "retry", "byogg"), "rewrap")
    for bad in ("a", "=3", "a..b=1", "a.=1"):
        with pytest.raises(ConfigError, match="expected KEY=VALUE"):
            parse_override(bad)


def test_apply_overrides_copies_and_creates_tables() -> None:
    base = {"pipeline": {"seed": 0, "depth": {"name": "sensor"}}}
    out = apply_overrides(base, ["pipeline.depth.name=tiny", "pipeline.cloud.n_points=100"])
    assert out == {"pipeline": {"seed": 0, "depth": {"name": "tiny"}, "cloud": {"n_points": 100}}}
    assert base["pipeline"]["depth"]["name"] == "sensor"  # the input is not changed
    with pytest.raises(ConfigError, match="pipeline.seed is a value, not a table"):
        apply_overrides(base, ["pipeline.seed.x=1"])


def test_to_table_of_a_dataclass() -> None:
    assert to_table(Outer()) == {
        "name": "antipodal",
        "inner": {"width_m": 0.08, "pair": [0.2, 2.0]},
        "mode": "fast",
        "path": "a/b.onnx",
        "K": [[1.0, 0.0], [0.0, 1.0]],
    }  # None is dropped: TOML has no null


def test_text_reads_back_and_flat_arrays_are_one_line(tmp_path: Path) -> None:
    doc = {
        "a": [1, 2, 3],
        "b": {"strs": ["x", "y, z", "[not] an array"], "nested": [[1, 2], [3]], "empty": [], "tables": [{"q": 1}]},
        "c": {"d": {"e": 0.5}},
    }
    text = toml_text(doc, header="line one\n\nline three")
    assert tomllib.loads(text) == doc
    assert text.startswith("# line one\n#\n# line three\n")
    assert "a = [1, 2, 3]\n" in text and '"y, z"' in text and "[1, 2]" in text
    path = write_toml(tmp_path / "c.toml", doc)
    assert read_toml(path) == doc


def test_read_toml_errors_name_the_file(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match="config file not found"):
        read_toml(tmp_path / "missing.toml")
    bad = tmp_path / "bad.toml"
    bad.write_text("a = [1,\n")
    with pytest.raises(ConfigError, match="bad.toml: not valid TOML"):
        read_toml(bad)
