import numpy as np
import pytest
from matplotlib.figure import Figure

from byogg.cogload.pupil import EyePupil, TrialPupil, TrialSpec, normalise_to_baseline
from byogg.viz.pupil import covariance_ellipse, write_pupil_figure


def test_covariance_ellipse_hand_computed():
    rng = np.random.default_rng(0)
    xy = rng.normal(size=(4000, 2)) * [3.0, 1.0]
    c, w, h, ang = covariance_ellipse(xy, coverage=1 - np.exp(-0.5))  # k^2 = 1: the 1-SD ellipse
    np.testing.assert_allclose(c, [0, 0], atol=0.1)
    assert w == pytest.approx(6.0, rel=0.05) and h == pytest.approx(2.0, rel=0.05)
    assert min(abs(ang), abs(abs(ang) - 180)) < 3.0
    # 68 % of 2-D normal samples fall inside the default ellipse
    c, w, h, ang = covariance_ellipse(xy)
    inside = (xy[:, 0] / (w / 2)) ** 2 + (xy[:, 1] / (h / 2)) ** 2 <= 1
    assert np.mean(inside) == pytest.approx(0.68, abs=0.02)


def _t(subject, method, k, left, right):
    spec = TrialSpec(subject=subject, method=method, trial=str(k), recording="r")
    return TrialPupil(spec=spec, start_s=0, stop_s=1, n_samples=1, fixation_fraction=1, fixation_source="ivt",
                      left=EyePupil(mm=left, n_used=1), right=EyePupil(mm=right, n_used=1))


def test_figure_is_written_with_and_without_baselines(tmp_path):
    rng = np.random.default_rng(1)
    trials = []
    for k in range(6):
        trials.append(_t("A1", "real-hand", k, 4 + 0.05 * rng.normal(), 4 + 0.05 * rng.normal()))
        trials.append(_t("A1", "ours", k, 4.2 + 0.1 * rng.normal(), 4.1 + 0.1 * rng.normal()))
        trials.append(_t("A1", "cc-ssc", k, 4.5 + 0.1 * rng.normal(), 4.4 + 0.1 * rng.normal()))
    trials.append(_t("A1", "b-ssc", 1, 4.4, 4.4))  # a single trial: no ellipse, no density
    trials.append(_t("A2", "ours", 1, 3.0, 3.0))  # no baseline: a note instead of points
    norm, _, _ = normalise_to_baseline(trials, "real-hand")
    p = write_pupil_figure(tmp_path / "fig.png", norm, baseline="real-hand", dpi=60)
    assert p.read_bytes()[:4] == b"\x89PNG" and p.stat().st_size > 5_000
    q = write_pupil_figure(tmp_path / "fig2.png", norm, baseline="real-hand", include_baseline=True, dpi=60)
    assert q.stat().st_size > 5_000
    empty = write_pupil_figure(tmp_path / "none.png", [], baseline="real-hand", dpi=40)
    assert empty.is_file()


def test_figure_counts_trials_against_the_table(tmp_path, monkeypatch):
    trials = [_t("A1", "real-hand", k, 4.0, 4.0) for k in range(3)] + [_t("A1", "ours", k, 4.2, 4.1) for k in range(2)]
    trials.append(_t("A1", "cc-ssc", 1, float("nan"), float("nan")))  # no value
    norm, _, _ = normalise_to_baseline(trials, "real-hand")
    texts: list[str] = []
    save = Figure.savefig

    def spy(fig, *args, **kwargs):  # the titles and panel texts as drawn
        texts.extend(t.get_text() for ax in fig.axes for t in [ax.title, *ax.texts])
        return save(fig, *args, **kwargs)

    monkeypatch.setattr(Figure, "savefig", spy)
    p = write_pupil_figure(tmp_path / "fig.png", norm, baseline="real-hand", dpi=60,
                           trials_in_table={("A1", "real-hand"): 3, ("A1", "ours"): 3, ("A1", "cc-ssc"): 4})
    assert p.stat().st_size > 5_000
    title = next(t for t in texts if t.startswith("A1"))
    assert "trials with a value" in title and "ours 2/3" in title and "cc-ssc 0/4" in title
    assert "no value: cc-ssc" in texts
