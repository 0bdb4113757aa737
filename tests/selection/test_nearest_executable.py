"""The executable preference of the selection: a mask of grasps the hand executes as planned."""

from __future__ import annotations

import numpy as np
import pytest

from byogg.errors import ConfigError, ShapeError
from byogg.selection import SelectionConfig, select_nearest, select_on_arrival

# grasp 0 nearest (3 cm), grasp 1 at 4.5 cm, grasp 2 at 12 cm
CENTRES = np.array([[0.0, 0.0, 0.23], [0.0, 0.025, 0.2374], [0.0, 0.0, 0.32]])
CAM = np.array([0.0, 0.0, 0.2])


def test_farther_executable_grasp_wins_over_a_nearer_mirrored_one() -> None:
    cfg = SelectionConfig()
    plain = select_nearest(CENTRES, CAM, cfg)
    assert plain.index == 0 and plain.triggered and not plain.executable_preferred
    s = select_nearest(CENTRES, CAM, cfg, np.array([False, True, True]))
    assert s.index == 1 and s.triggered and s.executable_preferred
    assert s.distance_m == pytest.approx(np.linalg.norm(CENTRES[1] - CAM))
    # the nearest is executable: unchanged, not flagged
    s3 = select_nearest(CENTRES, CAM, cfg, np.array([True, False, True]))
    assert s3 == plain


def test_the_trigger_stays_the_nearest_grasps() -> None:
    """The candidate may be farther than the trigger distance: the approach ends when it did before."""
    cam = np.array([0.0, 0.0, 0.16])  # grasp 0 at 7 cm (triggers), grasp 1 (same spot) at 8.1 cm
    cfg = SelectionConfig(trigger_distance_m=0.08)
    s = select_nearest(CENTRES, cam, cfg, np.array([False, True, True]))
    assert s.index == 1 and s.triggered and s.distance_m > 0.08
    far = np.array([0.0, 0.0, 0.1])  # nothing within the trigger distance: no trigger either way
    s2 = select_nearest(CENTRES, far, cfg, np.array([False, True, True]))
    assert s2.index == 1 and not s2.triggered


def test_falls_back_when_no_executable_grasp_is_on_the_same_spot() -> None:
    cfg = SelectionConfig()
    plain = select_nearest(CENTRES, CAM, cfg)
    assert select_nearest(CENTRES, CAM, cfg, np.zeros(3, dtype=bool)) == plain
    # grasp 2 is executable but 9 cm from the nearest grasp: not the same spot, the nearest is kept
    assert select_nearest(CENTRES, CAM, cfg, np.array([False, False, True])) == plain
    # grasp 1 is 2.6 cm from the nearest: outside a 2 cm spot
    tight = SelectionConfig(executable_radius_m=0.02)
    assert select_nearest(CENTRES, CAM, tight, np.array([False, True, True])) == select_nearest(
        CENTRES, CAM, tight
    )
    with pytest.raises(ConfigError, match="executable_radius_m"):
        SelectionConfig(executable_radius_m=0.0)


def test_flag_off_or_no_mask_is_the_old_rule() -> None:
    off = SelectionConfig(prefer_executable=False)
    assert select_nearest(CENTRES, CAM, off, np.array([False, True, True])) == select_nearest(
        CENTRES, CAM, off
    )
    assert select_nearest(CENTRES, CAM, SelectionConfig(), None).index == 0
    with pytest.raises(ShapeError, match="executable"):
        select_nearest(CENTRES, CAM, SelectionConfig(), np.ones(2, dtype=bool))
    with pytest.raises(ConfigError, match="prefer_executable"):
        SelectionConfig(prefer_executable="yes")  # type: ignore[arg-type]


def _wall(z_m: float, half_m: float = 0.04, step_m: float = 0.005) -> np.ndarray:
    g = np.arange(-half_m, half_m + 1e-9, step_m)
    x, y = np.meshgrid(g, g)
    return np.stack([x.ravel(), y.ravel(), np.full(x.size, z_m)], axis=1)


def test_arrival_rule_prefers_an_executable_grasp_on_the_surface_and_falls_back() -> None:
    cloud = _wall(0.5)
    T = np.eye(4)
    T[2, 3] = 0.475
    # 0: on the surface, nearest; 1: on the surface, 1 cm farther; 2: a neighbour's (contact off the surface)
    centres = np.array([[0.06, 0.0, 0.48], [0.07, 0.0, 0.48], [-0.03, 0.0, 0.47]])
    contacts = np.array([[0.035, 0.0, 0.51], [0.03, 0.0, 0.505], [-0.09, 0.0, 0.5]])
    cfg = SelectionConfig()
    plain = select_on_arrival(centres, contacts, cloud, T, cfg)
    assert plain.triggered and plain.index == 0 and plain.rule == "arrival"
    s = select_on_arrival(centres, contacts, cloud, T, cfg, np.array([False, True, True]))
    assert s.triggered and s.index == 1 and s.rule == "arrival" and s.executable_preferred
    # only the neighbour's grasp is executable: never chosen (not on the surface); fall back to the surface's
    s2 = select_on_arrival(centres, contacts, cloud, T, cfg, np.array([False, False, True]))
    assert s2 == plain
    off = SelectionConfig(prefer_executable=False)
    assert select_on_arrival(centres, contacts, cloud, T, off, np.array([False, True, True])) == plain
