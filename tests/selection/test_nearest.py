import numpy as np
import pytest

from byogg.errors import ConfigError
from byogg.selection import SelectionConfig, select_nearest


def test_nearest_within_pool_and_trigger():
    c = np.array([[0.0, 0.0, 0.5], [0.1, 0.0, 0.3], [0.0, 0.0, 0.2]])
    cfg = SelectionConfig()
    s = select_nearest(c, np.zeros(3), cfg)
    assert s.index == 2 and s.distance_m == pytest.approx(0.2) and not s.triggered
    s = select_nearest(c, np.array([0.0, 0.0, 0.16]), cfg)
    assert s.index == 2 and s.triggered
    # Outside the pool radius: no candidate.
    s = select_nearest(c, np.array([0.0, 0.0, -0.2]), cfg)
    assert s.index is None and not s.triggered and s.distance_m == float("inf")


def test_threshold_is_configurable_and_strict():
    c = np.array([[0.0, 0.0, 0.06]])
    assert not select_nearest(c, np.zeros(3), SelectionConfig()).triggered
    assert select_nearest(c, np.zeros(3), SelectionConfig(trigger_distance_m=0.08)).triggered
    assert not select_nearest(c, np.zeros(3), SelectionConfig(trigger_distance_m=0.06)).triggered


def test_empty_and_nan():
    assert select_nearest(np.zeros((0, 3)), np.zeros(3), SelectionConfig()).index is None
    assert select_nearest(np.ones((2, 3)), np.array([np.nan, 0, 0]), SelectionConfig()).index is None


def test_bad_config():
    with pytest.raises(ConfigError, match="trigger_distance_m"):
        SelectionConfig(trigger_distance_m=0.5, pool_radius_m=0.3)
    with pytest.raises(ConfigError, match="pool_radius_m"):
        SelectionConfig(pool_radius_m=-1)


@pytest.mark.parametrize(
    "field, value",
    [
        ("pool_radius_m", 10.0),
        ("trigger_distance_m", 0.0),
        ("arrival_distance_m", 1.0),
        ("arrival_pool_m", 0.0),
        ("arrival_ray_radius_m", float("nan")),
        ("executable_radius_m", 1.0),
        ("prefer_executable", 1),
    ],
)
def test_config_rules_name_the_field(field, value):
    with pytest.raises(ConfigError, match=rf"^selection\.{field}: expected .+, got "):
        SelectionConfig(**{field: value})


# ---- the arrival rule -------------------------------------------------------------------------------


def _wall_cloud(z_m: float, half_m: float = 0.1, step_m: float = 0.005) -> np.ndarray:
    g = np.arange(-half_m, half_m + 1e-9, step_m)
    x, y = np.meshgrid(g, g)
    return np.stack([x.ravel(), y.ravel(), np.full(x.size, z_m)], axis=1)


def test_surface_ahead_first_point_on_the_axis():
    from byogg.selection import surface_ahead

    cloud = np.vstack([_wall_cloud(0.5), _wall_cloud(0.3) + [0.3, 0.0, 0.0]])  # a wall ahead, another off-axis
    d, hit = surface_ahead(cloud, np.zeros(3), np.array([0.0, 0.0, 1.0]), 0.01)
    assert d == pytest.approx(0.5) and abs(hit[0]) <= 0.01
    d2, hit2 = surface_ahead(cloud, np.zeros(3), np.array([0.0, 0.0, -1.0]), 0.01)
    assert d2 == np.inf and hit2 is None


def _pose_at(z_m: float) -> np.ndarray:
    T = np.eye(4)
    T[2, 3] = z_m
    return T


def test_arrival_fires_at_the_surface_on_its_grasp_not_a_neighbours():
    from byogg.selection import select_on_arrival

    cloud = _wall_cloud(0.5, half_m=0.04)
    # grasp 0: on the surface ahead but planned from the side (centre 6 cm off the path);
    # grasp 1: a neighbour's, nearer to the camera but with its contact 9 cm from the surface hit
    centres = np.array([[0.06, 0.0, 0.48], [-0.05, 0.0, 0.47]])
    contacts = np.array([[0.035, 0.0, 0.51], [-0.09, 0.0, 0.5]])
    cfg = SelectionConfig()
    far = select_on_arrival(centres, contacts, cloud, _pose_at(0.40), cfg)
    assert not far.triggered and far.index is None  # 10 cm from the surface: still approaching
    near = select_on_arrival(centres, contacts, cloud, _pose_at(0.475), cfg)
    assert near.triggered and near.index == 0 and near.rule == "arrival"
    assert near.distance_m == pytest.approx(np.hypot(0.06, 0.005))
    # the paper's rule alone would not fire here (no centre within 5 cm)
    assert not select_nearest(centres, np.array([0.0, 0.0, 0.475]), cfg).triggered
    off = SelectionConfig(arrival_distance_m=0.0)
    assert not select_on_arrival(centres, contacts, cloud, _pose_at(0.475), off).triggered


def test_arrival_config_validation():
    with pytest.raises(ConfigError, match="arrival_distance_m"):
        SelectionConfig(arrival_distance_m=-0.01)
    with pytest.raises(ConfigError, match="arrival_object_m"):
        SelectionConfig(arrival_object_m=0.0)
