"""benchmarks/compare.py: the ratio statistics and the result-path lookup (the benchmarks themselves are not run)."""

from __future__ import annotations

import importlib.util
import math
import sys
from pathlib import Path

import numpy as np
import pytest

BENCH_DIR = Path(__file__).resolve().parents[2] / "benchmarks"


@pytest.fixture(scope="module")
def compare():
    sys.path.insert(0, str(BENCH_DIR))
    try:
        spec = importlib.util.spec_from_file_location("bench_compare", BENCH_DIR / "compare.py")
        mod = importlib.util.module_from_spec(spec)
        sys.modules["bench_compare"] = mod  # dataclasses look their module up here
        spec.loader.exec_module(mod)
        yield mod
    finally:
        sys.modules.pop("bench_compare", None)
        sys.path.remove(str(BENCH_DIR))


def test_ratio_is_the_geometric_mean_of_round_ratios(compare):
    new, base = [2.0, 8.0, 4.0], [1.0, 4.0, 1.0]  # round ratios 2, 2, 4
    got = compare.ratio_ci(new, base)
    assert got["ratio"] == pytest.approx((2 * 2 * 4) ** (1 / 3))
    logs = np.log([2.0, 2.0, 4.0])
    half = 4.302652729911275 * logs.std(ddof=1) / math.sqrt(3)  # t(0.975, 2)
    assert got["ci95"] == pytest.approx([math.exp(logs.mean() - half), math.exp(logs.mean() + half)])
    assert got["rounds"] == 3


def test_equal_sides_give_ratio_one_with_a_zero_width_interval(compare):
    got = compare.ratio_ci([5.0, 6.0], [5.0, 6.0])
    assert got["ratio"] == pytest.approx(1.0)
    assert got["ci95"] == pytest.approx([1.0, 1.0])


def test_dig_reads_dotted_paths_and_names_a_missing_one(compare):
    data = {"a": {"b": {"median_ms": 3}}}
    assert compare.dig(data, "a.b.median_ms") == 3.0
    with pytest.raises(KeyError, match="a.c"):
        compare.dig(data, "a.c")


def test_every_compared_benchmark_script_exists(compare):
    for bench in compare.BENCHES.values():
        assert (BENCH_DIR / bench.script).is_file(), bench.script


def test_write_result_follows_the_override(compare, tmp_path, monkeypatch):
    import common

    target = tmp_path / "x" / "r.json"
    monkeypatch.setenv("BYOGG_BENCH_RESULT", str(target))
    assert common.write_result("bench_x", {"v": 1}) == target
    assert '"v": 1' in target.read_text()


def test_run_once_gives_the_sequences_folder_to_the_script(compare, tmp_path):
    script = tmp_path / "bench_echo.py"
    script.write_text(
        "import json, os, sys\n"
        "json.dump({'arg': {'n': float(len(sys.argv[2]))}}, open(os.environ['BYOGG_BENCH_RESULT'], 'w'))\n"
    )
    bench = compare.Bench(str(script), ("--sequences-dir", compare.SEQUENCES), ("arg.n",))
    seqs = tmp_path / "seqs-12345"
    assert compare.run_once(bench, tmp_path, tmp_path, seqs) == {"arg.n": float(len(str(seqs)))}
    assert compare.SEQUENCES in compare.BENCHES["pipeline_sequences"].args


def test_a_missing_sequences_dir_is_a_usage_error(compare, tmp_path, capsys):
    with pytest.raises(SystemExit) as e:
        compare.main(["--base", "HEAD", "--bench", "pipeline_sequences", "--sequences-dir", str(tmp_path / "none")])
    assert e.value.code == 2 and "--sequences-dir" in capsys.readouterr().err
