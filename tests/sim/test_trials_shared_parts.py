"""The trial study's shared parts: one tremor model, one grasp frame, one positivity check, one CSV schema, one
co-contraction detector setting."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from byogg.control.emg import CoContractionConfig, CoContractionDetector
from byogg.errors import ConfigError
from byogg.eval import trials as analysis
from byogg.geometry.se3 import make_T, so3_exp
from byogg.io.trials_csv import ALL_COLUMNS, TRIALS_CSV_COLUMNS
from byogg.sim.judge import JudgeConfig
from byogg.sim.ssc import SscConfig, SscUser
from byogg.sim.trials import ByoggConfig, StudyConfig, StudySettings, TrialResult
from byogg.sim.trials.aim import grasp_in_mj
from byogg.sim.users import EMG_RATE_HZ, EmgSynth, Tremor, make_subject
from byogg.types import Grasp
from byogg.validate import check_positive


def test_tremor_is_the_sum_of_three_sinusoids_per_axis():
    f = np.array([[6.0, 7.0, 8.0], [9.0, 10.0, 11.0], [6.5, 7.5, 8.5]])
    ph = np.array([[0.0, 0.5, 1.0], [1.5, 2.0, 2.5], [3.0, 3.5, 4.0]])
    tr = Tremor(0.001, f, ph)
    t = 0.123
    want = (
        0.001
        / math.sqrt(3)
        * np.array([sum(math.sin(2 * math.pi * f[k, j] * t + ph[k, j]) for k in range(3)) for j in range(3)])
    )
    np.testing.assert_allclose(tr(t), want, rtol=0, atol=1e-15)
    ts = np.linspace(0.0, 2.0, 201)
    arr = tr(ts)
    assert arr.shape == (201, 3)
    np.testing.assert_array_equal(arr[37], tr(float(ts[37])))  # the same numbers one sample at a time
    assert np.abs(arr).max() <= 0.001 * math.sqrt(3) + 1e-12


def test_tremor_draw_uses_the_frequency_band():
    tr = Tremor.draw(0.0005, np.random.default_rng(3), hz=(6.0, 11.0))
    assert tr.f.shape == tr.ph.shape == (3, 3)
    assert 6.0 <= tr.f.min() and tr.f.max() <= 11.0
    assert 0.0 <= tr.ph.min() and tr.ph.max() <= 2 * math.pi
    # the same generator state gives the same person
    np.testing.assert_array_equal(tr(0.7), Tremor.draw(0.0005, np.random.default_rng(3))(0.7))


def test_grasp_in_mj_is_the_grasp_frame_moved_onto_the_contact_line():
    a = np.array([0.0, 0.0, 1.0])
    b = np.array([1.0, 0.0, 0.0])
    g = Grasp(contact_m=np.array([0.01, 0.02, 0.30]), approach=a, baseline=b, width_m=0.06, score=1.0)
    T_mj_F0 = make_T(so3_exp([0.3, -0.2, 0.9]), [0.1, -0.4, 0.8])
    G, R = grasp_in_mj(g, T_mj_F0)
    # the point between the finger contacts, c + w/2 b, in the MuJoCo world
    np.testing.assert_allclose(G, T_mj_F0[:3, :3] @ np.array([0.04, 0.02, 0.30]) + T_mj_F0[:3, 3], atol=1e-12)
    np.testing.assert_allclose(R[:, 0], T_mj_F0[:3, :3] @ b, atol=1e-12)  # closing axis
    np.testing.assert_allclose(R[:, 2], T_mj_F0[:3, :3] @ a, atol=1e-12)  # approach
    np.testing.assert_allclose(R[:, 1], np.cross(R[:, 2], R[:, 0]), atol=1e-12)


@pytest.mark.parametrize("bad", [float("nan"), float("inf"), -1.0, 0.0, "1"])
def test_check_positive_rejects(bad):
    with pytest.raises(ConfigError, match=r"^judge\.lift_s: expected a finite number > 0, got "):
        check_positive("judge.lift_s", bad)


def test_check_positive_accepts_and_configs_use_it():
    check_positive("x", 1e-9)
    check_positive("x", np.float32(2.0))
    check_positive("x", 0.0, allow_zero=True)
    with pytest.raises(ConfigError, match=r"^judge\.hold_s: expected a finite number > 0, got -2\.0$"):
        JudgeConfig(hold_s=-2.0)
    with pytest.raises(ConfigError, match=r"^ssc\.settle_s: expected a finite number > 0, got nan$"):
        SscConfig(settle_s=float("nan"))
    with pytest.raises(ConfigError, match=r"^trial\.byogg\.t_grasp_s: expected a finite number > 0, got 0\.0$"):
        ByoggConfig(t_grasp_s=0.0)


def test_trials_csv_schema_has_one_definition():
    """The trial row is the CSV schema of byogg.io (every column, in order); the analysis reads the same header."""
    assert analysis.TRIALS_CSV_COLUMNS is TRIALS_CSV_COLUMNS
    assert tuple(f.name for f in dataclasses.fields(TrialResult)) == ALL_COLUMNS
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


def test_ssc_switch_and_byogg_trigger_use_one_detector_setting():
    """The CC-SSC user's switch recognises exactly the co-contractions byogg's trigger recognises."""
    cfg = StudyConfig(study=StudySettings(method="cc-ssc")).trial
    assert cfg.cocontraction == CoContractionConfig()  # the authors' trigger: no hold
    subject = make_subject(0, 2)
    user = SscUser(
        subject,
        SscConfig(),
        np.random.default_rng(0),
        0,
        lambda dt, q, f: (q, 0.0),
        lambda: 0.0,
        np.zeros(2),
        0.0,
        (0, 70),
        np.array([[-90.0, 90.0], [-49.0, 33.0]]),
        cocontraction=cfg.cocontraction,
    )
    assert user.detector.config == cfg.cocontraction
    byogg_trigger = CoContractionDetector(cfg.cocontraction)
    emg = EmgSynth(subject, np.random.default_rng(1), trials_done=20)
    t, fired_ssc, fired_byogg, n_leak = 0.0, [], [], 0
    for _ in range(60):
        acts, leak = emg.cocontraction()
        n_leak += leak
        a_ssc = a_byogg = False
        for a in np.concatenate([acts, np.zeros((150, 2))]):  # the attempt, then 1.5 s of rest
            e_o, e_c = emg.sample(float(a[0]), float(a[1]))
            a_ssc |= user.detector.update(t, e_o, e_c)
            a_byogg |= byogg_trigger.update(t, e_o, e_c)
            t += 1.0 / EMG_RATE_HZ
        fired_ssc.append(a_ssc)
        fired_byogg.append(a_byogg)
    assert fired_ssc == fired_byogg
    assert 45 <= sum(fired_ssc) < 60 and n_leak >= 1  # most attempts recognised, the weak ones not
    # a co-contraction above threshold for one sample only is a switch, as it is a trigger (no hold)
    user.detector.reset()
    assert [user.detector.update(t, v, v) for t, v in [(0.0, 0.1), (0.01, 3.0), (0.02, 0.1)]] == [
        False,
        True,
        False,
    ]
