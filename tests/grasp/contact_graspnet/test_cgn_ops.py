"""The PointNet++ ops against brute-force NumPy versions of the original kernels (cgn_reference_ops)."""

from __future__ import annotations

import numpy as np
import pytest

torch = pytest.importorskip("torch")

import cgn_reference_ops as ref  # noqa: E402

from byogg.grasp.contact_graspnet import ops  # noqa: E402


def _t(a: np.ndarray) -> torch.Tensor:
    return torch.from_numpy(np.ascontiguousarray(a, dtype=np.float32))[None]


def _cloud(rng: np.random.Generator, n: int, dup: int = 0) -> np.ndarray:
    """n points in a 0.3 m cube; with ``dup``, the cloud is ``dup`` distinct points repeated in shuffled order."""
    if not dup:
        return rng.uniform(-0.15, 0.15, (n, 3)).astype(np.float32)
    base = rng.uniform(-0.15, 0.15, (dup, 3)).astype(np.float32)
    return base[rng.integers(0, dup, n)]


@pytest.mark.parametrize(
    ("n", "m", "dup"),
    [(300, 40, 0), (1300, 60, 0), (1300, 60, 25), (700, 90, 5), (513, 30, 2)],
)
def test_fps_matches_kernel(n: int, m: int, dup: int) -> None:
    """Random clouds, and clouds of few distinct points (ties everywhere, more samples than points)."""
    xyz = _cloud(np.random.default_rng(n + m + dup), n, dup)
    got = ops.farthest_point_sample(_t(xyz), m)[0].numpy()
    np.testing.assert_array_equal(got, ref.fps(xyz, m))
    assert got[0] == 0


def test_fps_tie_rule_beyond_one_block() -> None:
    """Equal farthest distances at indices 5 and 5 + 512 + 1: the kernel keeps the lower thread (index % 512)."""
    n = 1100
    xyz = np.zeros((n, 3), dtype=np.float32)
    xyz[5] = (1.0, 0.0, 0.0)
    xyz[518] = (-1.0, 0.0, 0.0)  # 518 % 512 = 6 > 5: index 5 wins
    xyz[1029] = (0.0, 1.0, 0.0)  # 1029 % 512 = 5, same thread as 5, later: 5 wins
    xyz[600] = (0.0, -1.0, 0.0)  # 600 % 512 = 88
    got = ops.farthest_point_sample(_t(xyz), 4)[0].numpy()
    np.testing.assert_array_equal(got, ref.fps(xyz, 4))
    xyz[1029] = (0.0, 0.0, 1.0)
    xyz[1] = (0.0, 0.0, 0.0)
    xyz[513] = (0.0, 0.0, -1.0)  # 513 % 512 = 1 < 5: wins against 5
    got = ops.farthest_point_sample(_t(xyz), 3)[0].numpy()
    assert got[1] == 513
    np.testing.assert_array_equal(got, ref.fps(xyz, 3))


@pytest.mark.parametrize(("n", "dup"), [(900, 0), (900, 40)])
def test_ball_query_matches_kernel(n: int, dup: int) -> None:
    rng = np.random.default_rng(7 + dup)
    xyz = _cloud(rng, n, dup)
    centres = xyz[rng.choice(n, 50, replace=False)]
    radii, ns = (0.02, 0.04, 0.08), (8, 16, 48)
    got = ops.ball_query(_t(xyz), _t(centres), radii, ns, chunk_elems=9000)
    for g, r, k in zip(got, radii, ns, strict=True):
        np.testing.assert_array_equal(g[0].numpy(), ref.ball_query(xyz, centres, r, k))


def test_ball_query_adversarial() -> None:
    """Fewer neighbours than nsample (padded with the first hit), no neighbour at all, a point on the radius."""
    xyz = np.array([[0.5, 0, 0], [0, 0, 0], [0.01, 0, 0], [0.3, 0, 0], [0.0, 0.03, 0], [0.01, 0, 0]], dtype=np.float32)
    centres = np.array([[0, 0, 0], [5, 5, 5], [0.0, 0.0, 0.0]], dtype=np.float32)
    got = ops.ball_query(_t(xyz), _t(centres), (0.03, 0.02), (4, 8))
    np.testing.assert_array_equal(got[0][0].numpy(), ref.ball_query(xyz, centres, 0.03, 4))
    np.testing.assert_array_equal(got[1][0].numpy(), ref.ball_query(xyz, centres, 0.02, 8))
    # index order, not distance order; point 4 lies at 0.03 exactly (not < r); padding repeats the first hit
    assert got[0][0, 0].tolist() == [1, 2, 5, 1]
    assert got[1][0, 0].tolist() == [1, 2, 5, 1, 1, 1, 1, 1]
    assert got[0][0, 1].tolist() == [0, 0, 0, 0]


def test_ball_query_independent_of_chunking() -> None:
    rng = np.random.default_rng(3)
    xyz = _cloud(rng, 2000)
    centres = _cloud(rng, 300)
    a = ops.ball_query(_t(xyz), _t(centres), (0.05,), (32,), chunk_elems=1 << 22)[0]  # groups of 64 centres
    b = ops.ball_query(_t(xyz), _t(centres), (0.05,), (32,), chunk_elems=2001)[0]  # one centre at a time
    assert torch.equal(a, b)
    np.testing.assert_array_equal(a[0, :80].numpy(), ref.ball_query(xyz, centres[:80], 0.05, 32))


def test_group_points_is_a_gather() -> None:
    rng = np.random.default_rng(4)
    feats = rng.normal(size=(50, 6)).astype(np.float32)
    idx = rng.integers(0, 50, (7, 5))
    got = ops.group_points(_t(feats), torch.from_numpy(idx)[None])[0].numpy()
    np.testing.assert_array_equal(got, feats[idx])


@pytest.mark.parametrize(("n", "m", "dup"), [(200, 60, 0), (120, 40, 8), (30, 2, 0), (30, 1, 0)])
def test_three_nn_and_interpolation(n: int, m: int, dup: int) -> None:
    """Random and duplicated known points (equal distances: the lower index first); fewer than three known."""
    rng = np.random.default_rng(n + m)
    q = _cloud(rng, n)
    known = _cloud(rng, m, dup)
    if n > 10:
        q[: min(5, m)] = known[:5]  # zero distance: the 1e-10 floor
    d, i = ops.three_nn(_t(q), _t(known))
    rd, ri = ref.three_nn(q, known)
    np.testing.assert_array_equal(i[0].numpy(), ri)
    np.testing.assert_array_equal(d[0].numpy(), rd)
    feats = rng.normal(size=(m, 9)).astype(np.float32)
    w = ops.inverse_distance_weights(d)
    got = ops.three_interpolate(_t(feats), i, w)[0].numpy()
    np.testing.assert_allclose(got, ref.interpolate(feats, rd, ri), rtol=1e-5, atol=1e-6)


def test_interpolation_weights_are_inverse_squared_distance() -> None:
    d2 = torch.tensor([[[1.0, 4.0, 0.0]]])
    w = ops.inverse_distance_weights(d2)[0, 0].tolist()
    inv = [1.0, 0.25, 1e10]
    assert w == pytest.approx([x / sum(inv) for x in inv], rel=1e-6)
