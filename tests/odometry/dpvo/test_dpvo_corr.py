"""DPVO's correlation, patch extraction, edge neighbours and soft aggregation against brute-force loops."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

torch = pytest.importorskip("torch")

from byogg.odometry.dpvo.corr import correlation, correlation_features, gather_patches, pyramid  # noqa: E402
from byogg.odometry.dpvo.net import SoftAgg, edge_neighbours  # noqa: E402


def _brute_corr(g, f, co, kk, jj):
    """Per edge, patch pixel and offset: the bilinear blend of the four integer-window dot products."""
    E, C, H, W = co.shape[0], f.shape[1], f.shape[2], f.shape[3]

    def val(j, y, x):
        return f[j, :, y, x] if 0 <= y < H and 0 <= x < W else torch.zeros(C, dtype=f.dtype)

    out = torch.zeros(E, 7, 7, 3, 3, dtype=f.dtype)
    for e, a, b in itertools.product(range(E), range(3), range(3)):
        x, y = co[e, 0, a, b].item(), co[e, 1, a, b].item()
        x0, y0 = math.floor(x), math.floor(y)
        for ox, oy in itertools.product(range(-3, 4), repeat=2):
            s = 0.0
            for (cx, wx), (cy, wy) in itertools.product([(0, 1 - (x - x0)), (1, x - x0)], [(0, 1 - (y - y0)), (1, y - y0)]):
                s += wx * wy * float(g[kk[e], :, a, b] @ val(int(jj[e]), y0 + oy + cy, x0 + ox + cx))
            out[e, ox + 3, oy + 3, a, b] = s
    return out


@pytest.fixture
def problem():
    gen = torch.Generator().manual_seed(3)
    K, C, F, H, W, E = 5, 8, 3, 9, 11, 9
    g = torch.randn(K, C, 3, 3, generator=gen, dtype=torch.float64)
    f = torch.randn(F, C, H, W, generator=gen, dtype=torch.float64)
    # coordinates over and beyond the map (partly outside windows), some exactly integer
    co = torch.rand(E, 2, 3, 3, generator=gen, dtype=torch.float64) * torch.tensor([W + 6.0, H + 6.0]).view(1, 2, 1, 1) - 3
    co[0] = co[0].floor()
    # edges 5..8: a reprojected 3x3 patch (spacing about 1 px; the shared-window path), one partly off the map
    grid = torch.stack(torch.meshgrid(torch.arange(-1.0, 2.0), torch.arange(-1.0, 2.0), indexing="xy"), dim=0)
    centres = torch.tensor([[3.3, 4.7], [7.9, 2.2], [0.4, 8.6], [10.6, 0.1]], dtype=torch.float64)
    co[5:] = centres[:, :, None, None] + grid[None].to(torch.float64) * torch.tensor([0.9, 1.2, 1.0, 1.6]).view(4, 1, 1, 1)
    kk = torch.randint(0, K, (E,), generator=gen)
    jj = torch.randint(0, F, (E,), generator=gen)
    return g, f, co, kk, jj


def test_correlation_matches_brute_force(problem):
    g, f, co, kk, jj = problem
    x0 = co[:, 0].floor()
    y0 = co[:, 1].floor()
    shared = ((x0 - x0[:, 1:2, 1:2]).abs().amax((1, 2)) <= 2) & ((y0 - y0[:, 1:2, 1:2]).abs().amax((1, 2)) <= 2)
    assert 0 < int(shared.sum()) < len(kk)  # both paths
    torch.testing.assert_close(correlation(g, f, co, kk, jj), _brute_corr(g, f, co, kk, jj), atol=1e-12, rtol=0)


def test_features_stack_levels_last_in_x_y_row_col_order(problem):
    g, f, co, kk, jj = problem
    f = torch.randn(3, 8, 16, 20, dtype=torch.float64)
    out = correlation_features(g, pyramid(f), co, kk, jj)
    assert out.shape == (1, co.shape[0], 882)
    lvl1 = _brute_corr(g, f, co, kk, jj)
    lvl2 = _brute_corr(g, torch.nn.functional.avg_pool2d(f, 4, 4), co / 4, kk, jj)
    e, ox, oy, a, b = 2, 1, 5, 2, 0
    flat = (((ox * 7 + oy) * 3 + a) * 3 + b) * 2
    assert out[0, e, flat].item() == pytest.approx(lvl1[e, ox, oy, a, b].item(), abs=1e-12)
    assert out[0, e, flat + 1].item() == pytest.approx(lvl2[e, ox, oy, a, b].item(), abs=1e-12)


def test_gather_patches_reads_the_window_with_zeros_outside():
    fmap = torch.arange(2 * 5 * 6, dtype=torch.float64).view(2, 5, 6)
    coords = torch.tensor([[2.0, 1.0], [0.0, 4.0]])
    out = gather_patches(fmap, coords, 1)
    assert out.shape == (2, 2, 3, 3)
    for m, (x, y) in enumerate([(2, 1), (0, 4)]):
        for c, dy, dx in itertools.product(range(2), range(3), range(3)):
            yy, xx = y + dy - 1, x + dx - 1
            want = fmap[c, yy, xx].item() if 0 <= yy < 5 and 0 <= xx < 6 else 0.0
            assert out[m, c, dy, dx].item() == want


def test_edge_neighbours_follow_target_frame_order_per_patch():
    kk = torch.tensor([4, 1, 4, 4, 1, 7, 4])
    jj = torch.tensor([5, 2, 1, 3, 0, 2, 3])  # patch 4: frames 5, 1, 3, 3 (tie keeps edge order)
    prev, nxt = edge_neighbours(kk, jj)
    want_prev, want_next = [-1] * 7, [-1] * 7
    for p in set(kk.tolist()):
        idx = sorted([e for e in range(7) if kk[e] == p], key=lambda e: int(jj[e]))
        for a, e in enumerate(idx):
            want_prev[e] = idx[a - 1] if a else -1
            want_next[e] = idx[a + 1] if a + 1 < len(idx) else -1
    assert prev.tolist() == want_prev and nxt.tolist() == want_next


def test_soft_aggregation_is_a_per_group_softmax():
    torch.manual_seed(0)
    agg = SoftAgg(6).double()
    x = torch.randn(1, 10, 6, dtype=torch.float64)
    group = torch.tensor([3, 9, 3, 3, 100, 9, 3, 100, 5, 9])
    out = agg(x, group)
    with torch.no_grad():
        for e in range(10):
            sel = group == group[e]
            w = torch.softmax(agg.g(x[0, sel]), dim=0)
            want = agg.h((w * agg.f(x[0, sel])).sum(0))
            torch.testing.assert_close(out[0, e], want, atol=1e-12, rtol=0)
    assert np.isfinite(out.detach().numpy()).all()
