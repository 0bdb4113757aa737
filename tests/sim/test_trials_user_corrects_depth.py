"""trial.byogg.user_corrects_depth: the byogg user wraps onto the selected grasp as it lies on the real object."""

from __future__ import annotations

import math

import numpy as np
import pytest

pytest.importorskip("mujoco")

from byogg.errors import ConfigError  # noqa: E402
from byogg.geometry.camera import HANNES_640x480  # noqa: E402
from byogg.sim.trials import (  # noqa: E402
    ByoggConfig,
    StudyConfig,
    StudySettings,
    TrialConfig,
    plan_trials,
    run_trial,
    seen_grasp_centre,
)
from byogg.types import DepthMap, Grasp  # noqa: E402

K = HANNES_640x480.scaled(160, 120)


def _grasp(centre: np.ndarray, width: float = 0.04) -> Grasp:
    b = np.array([1.0, 0.0, 0.0])
    return Grasp(
        contact_m=centre - 0.5 * width * b,
        approach=np.array([0.0, 0.0, 1.0]),
        baseline=b,
        width_m=width,
        score=1.0,
    )


def _plane(z: float) -> np.ndarray:
    return np.full((K.height_px, K.width_px), z, dtype=np.float32)


def _d0(z: float) -> DepthMap:
    return DepthMap(depth_m=_plane(z), valid_mask=np.ones((K.height_px, K.width_px), bool), intrinsics=K)


def _pixel(p: np.ndarray) -> tuple[float, float]:
    return K.fx * p[0] / p[2] + K.cx, K.fy * p[1] / p[2] + K.cy


def test_the_centre_moves_along_its_ray_by_the_depth_error():
    c = np.array([0.03, -0.02, 0.52])
    # D0 says the surface is at 0.50 m where it really is at 0.56 m: the user goes 6 cm deeper, same pixel
    moved, shift = seen_grasp_centre(_grasp(c), _plane(0.56), _d0(0.50))
    assert shift == pytest.approx(0.06, abs=1e-6)
    assert moved[2] == pytest.approx(0.58, abs=1e-6)
    assert np.allclose(_pixel(moved), _pixel(c), atol=1e-9)
    # and nearer when D0 is too far
    moved, shift = seen_grasp_centre(_grasp(c), _plane(0.45), _d0(0.50))
    assert shift == pytest.approx(-0.05, abs=1e-6) and moved[2] == pytest.approx(0.47, abs=1e-6)


def test_the_median_of_the_window_ignores_invalid_pixels():
    c = np.array([0.0, 0.0, 0.5])
    true = _plane(0.60)
    u, v = (int(round(x)) for x in _pixel(c))
    true[v - 4 : v, u - 4 : u + 5] = 0.0  # no true depth on 36 of the 81 pixels
    d0 = _d0(0.50)
    mask = d0.valid_mask.copy()
    mask[v + 1 :, :] = False  # nor estimated depth below the centre row
    _, shift = seen_grasp_centre(_grasp(c), true, DepthMap(depth_m=d0.depth_m, valid_mask=mask, intrinsics=K))
    assert shift == pytest.approx(0.10, abs=1e-6)


def test_nothing_moves_without_a_measure():
    c = np.array([0.03, -0.02, 0.52])
    for true, d0 in (
        (_plane(0.5), _d0(0.5)),  # sensor depth: D0 is the truth
        (None, _d0(0.5)),  # no true depth
        (np.zeros_like(_plane(0.0)), _d0(0.5)),  # none valid
    ):
        moved, shift = seen_grasp_centre(_grasp(c), true, d0)
        assert shift == 0.0 and np.array_equal(moved, c)
    behind = np.array([0.0, 0.0, -0.5])  # behind the camera
    moved, shift = seen_grasp_centre(_grasp(behind), _plane(0.6), _d0(0.5))
    assert shift == 0.0 and np.array_equal(moved, behind)
    far_off = np.array([5.0, 0.0, 0.5])  # projects outside the image
    moved, shift = seen_grasp_centre(_grasp(far_off), _plane(0.6), _d0(0.5))
    assert shift == 0.0 and np.array_equal(moved, far_off)


def test_flag_must_be_a_bool():
    with pytest.raises(ConfigError, match=r"^trial\.byogg\.user_corrects_depth: expected a bool"):
        ByoggConfig(user_corrects_depth=1)


@pytest.mark.slow
def test_with_sensor_depth_the_option_changes_nothing():
    spec = plan_trials(1, 1, ("small_box",), seed=0)[0]
    cam = HANNES_640x480.scaled(320, 240)
    assert ByoggConfig().user_corrects_depth  # the default

    def study(corrects: bool) -> StudyConfig:
        trial = TrialConfig(camera=cam, byogg=ByoggConfig(user_corrects_depth=corrects))
        return StudyConfig(study=StudySettings(objects=("small_box",)), trial=trial)

    a = run_trial(spec, study(False)).row()
    b = run_trial(spec, study(True)).row()
    assert b["aim_shift_m"] == 0.0 and math.isnan(a["aim_shift_m"])
    assert b["n_grasps"] > 0 and math.isfinite(b["grasp_error_m"])  # it got as far as the wrap

    def strip(r: dict) -> dict:
        return {
            k: None if isinstance(v, float) and math.isnan(v) else v
            for k, v in r.items()
            if k not in ("wall_s", "aim_shift_m")
        }

    assert strip(a) == strip(b)
