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


def test_right_hand_fold_reaches_the_pipelines_hand():
    from byogg.sim.trials import TrialConfig, _pipeline

    on, off = _pipeline(TrialConfig()), _pipeline(TrialConfig(right_hand_fold_wps=False))
    assert on.hand.config.right_hand_fold_wps is True
    assert off.hand.config.right_hand_fold_wps is False
    r = CliRunner().invoke(cli, ["sim", "trials", "--help"])
    assert "--no-right-hand-fold" in r.output


def test_byogg_retry_option_reaches_the_study_config(tmp_path):
    import json

    from byogg.sim.trials import BYOGG_RETRIES, SSC_RETRIES

    r = CliRunner().invoke(cli, ["sim", "trials", "--help"])
    assert "--byogg-retry" in r.output and "[default: retrigger]" in " ".join(r.output.split())
    assert "--ssc-retry" in r.output and "[default: rereach]" in " ".join(r.output.split())
    for choices in (BYOGG_RETRIES, SSC_RETRIES):
        assert f"[{'|'.join(choices)}]" in r.output  # the choices are the trial module's
    base = ["sim", "trials", "--method", "b-ssc", "--subjects", "1", "--trials-per-object", "1"]
    base += ["--objects", "baseball", "--workers", "1", "--no-progress"]
    r = CliRunner().invoke(cli, base + ["--byogg-retry", "again", "--out", str(tmp_path / "bad")])
    assert r.exit_code == 2 and "--byogg-retry" in r.output and not (tmp_path / "bad").exists()
    r = CliRunner().invoke(
        cli, base + ["--byogg-retry", "rewrap", "--ssc-retry", "rewrap", "--out", str(tmp_path / "run")]
    )
    assert r.exit_code == 0, r.output
    cfg = json.loads((tmp_path / "run" / "config.json").read_text())["config"]
    assert cfg["byogg_retry"] == "rewrap" and cfg["ssc_retry"] == "rewrap" and cfg["retry_lift_m"] == 0.10
