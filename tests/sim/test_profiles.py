"""The motion profiles of the simulated user (byogg.sim.profiles), against values computed by hand."""

from __future__ import annotations

import math

import numpy as np
import pytest

from byogg.geometry.se3 import make_T, rot_z
from byogg.sim.mjspec import quat_wxyz
from byogg.sim.profiles import minimum_jerk, minimum_jerk_pose


def test_minimum_jerk_values():
    # s(tau) = 10 tau^3 - 15 tau^4 + 6 tau^5: s(1/4) = 10/64 - 15/256 + 6/1024 = 106/1024, s(3/4) = 1 - s(1/4)
    s = minimum_jerk([0.0, 0.25, 0.5, 0.75, 1.0])
    np.testing.assert_allclose(s, [0.0, 106 / 1024, 0.5, 918 / 1024, 1.0], rtol=0, atol=1e-15)
    assert minimum_jerk([-0.5, 1.5]).tolist() == [0.0, 1.0]  # clipped to [0, 1]


def test_minimum_jerk_rest_to_rest():
    t = np.linspace(0, 1, 101)
    s = minimum_jerk(t)
    assert s[0] == 0 and s[-1] == pytest.approx(1.0) and float(minimum_jerk(0.5)) == pytest.approx(0.5)
    v = np.gradient(s, t)
    a = np.gradient(v, t)
    assert np.all(np.diff(s) >= 0)
    assert abs(v[0]) < 1e-2 and abs(v[-1]) < 1e-2  # rest to rest
    assert abs(a[1]) < 0.15 * np.abs(a).max() and abs(a[-2]) < 0.15 * np.abs(a).max()  # no jump in acceleration
    assert v.max() == pytest.approx(1.875, abs=1e-3)  # peak speed 15/8 at the middle


def test_minimum_jerk_pose_halfway():
    T0 = make_T(np.eye(3), [0.0, 0.0, 0.0])
    T1 = make_T(rot_z(math.pi / 2), [0.2, -0.4, 0.6])
    np.testing.assert_allclose(minimum_jerk_pose(T0, T1, 0.0), T0, atol=1e-12)
    np.testing.assert_allclose(minimum_jerk_pose(T0, T1, 1.0), T1, atol=1e-12)
    mid = minimum_jerk_pose(T0, T1, 0.5)
    np.testing.assert_allclose(mid[:3, 3], [0.1, -0.2, 0.3], atol=1e-12)  # position linear in s
    np.testing.assert_allclose(mid[:3, :3], rot_z(math.pi / 4), atol=1e-12)  # half the rotation


def test_quat_wxyz_order():
    # 90 deg about z: (w, x, y, z) = (cos 45, 0, 0, sin 45), MuJoCo's order
    assert quat_wxyz(rot_z(math.pi / 2)) == pytest.approx([math.sqrt(0.5), 0.0, 0.0, math.sqrt(0.5)], abs=1e-12)
