"""Fuzzed run and study configuration files (``byogg run --config``, ``byogg sim trials --config``).

A complete resolved config (what every output folder holds), then one field broken: a value of the wrong
type, NaN, huge or negative, a key removed or unknown, a table where a value belongs or the reverse, or
the text's bytes mutated. Loading it gives a config or one ConfigError line naming the file.
"""

from __future__ import annotations

from typing import Any

import tomli_w
from fuzz_harness import FUZZ, check_reader, mutated_bytes, weird_number
from hypothesis import given
from hypothesis import strategies as st

from byogg.io.toml import toml_text
from byogg.run.config import RunConfig, load_run_config, run_config_table
from byogg.sim.trials.config import StudyConfig, load_study_config, study_table

DOCS = {"run": run_config_table(RunConfig()), "study": study_table(StudyConfig())}
LOADERS = {"run": load_run_config, "study": load_study_config}


def _leaves(table: dict[str, Any], prefix: tuple[str, ...] = ()) -> list[tuple[str, ...]]:
    out = []
    for k, v in table.items():
        out.append(prefix + (k,))
        if isinstance(v, dict):
            out += _leaves(v, prefix + (k,))
    return out


def _copy(t: Any) -> Any:
    return {k: _copy(v) for k, v in t.items()} if isinstance(t, dict) else t


def toml_value() -> st.SearchStrategy[Any]:
    """What TOML can hold where a config value belongs: a weird scalar (no None: TOML has no null), an array, a table."""
    scalar = weird_number().filter(lambda v: v is not None and not (isinstance(v, int) and abs(v) >= 2**63))
    return st.one_of(scalar, st.lists(scalar, max_size=3), st.dictionaries(st.text(max_size=4), scalar, max_size=2))


@st.composite
def damaged_config(draw) -> tuple[str, bytes]:
    kind = draw(st.sampled_from(sorted(DOCS)))
    doc = _copy(DOCS[kind])
    if draw(st.integers(0, 4)) == 0:
        return kind, draw(mutated_bytes(toml_text(doc).encode()))
    for _ in range(draw(st.integers(1, 2))):
        path = draw(st.sampled_from(_leaves(doc)))
        node = doc
        for k in path[:-1]:
            node = node[k]
        how = draw(st.sampled_from(["value", "value", "value", "delete", "unknown"]))
        if how == "value":
            node[path[-1]] = draw(toml_value())
        elif how == "delete":
            del node[path[-1]]
        else:
            node[draw(st.text(min_size=1, max_size=6))] = draw(toml_value())
    return kind, tomli_w.dumps(doc).encode()


@FUZZ
@given(case=damaged_config())
def test_a_damaged_config_file_loads_or_fails_in_one_line_naming_it(tmp_path_factory, case):
    kind, data = case
    path = tmp_path_factory.mktemp("cfg") / "config.toml"
    path.write_bytes(data)
    check_reader(f"{kind}_config", lambda: LOADERS[kind](path), names=[path])
