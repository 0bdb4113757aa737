"""``byogg sim trials --max-attempts``: the attempt limit is an option with a documented range."""

from __future__ import annotations

from click.testing import CliRunner

from byogg.cli.main import cli


def test_max_attempts_option_is_listed_and_range_checked(tmp_path):
    r = CliRunner().invoke(cli, ["sim", "trials", "--help"])
    assert r.exit_code == 0 and "--max-attempts" in r.output and "[default: 2" in r.output
    for bad in ("0", "6"):
        r = CliRunner().invoke(
            cli,
            ["sim", "trials", "--method", "b-ssc", "--subjects", "1", "--trials-per-object", "1"]
            + ["--max-attempts", bad, "--out", str(tmp_path / "run")],
        )
        assert r.exit_code == 2 and "--max-attempts" in r.output, r.output
        assert not (tmp_path / "run").exists()
