"""Depth in millimetre steps: what a depth PNG stores reads back bit for bit."""

from __future__ import annotations

import numpy as np

from byogg.io.images import quantize_depth_mm, read_depth_png, write_depth_png


def test_quantized_depth_is_what_a_depth_png_reads_back(tmp_path):
    rng = np.random.default_rng(0)
    d = rng.uniform(0.1, 3.0, (24, 32)).astype(np.float32)
    d[0, :4] = [0.0, -1.0, np.nan, np.inf]  # no value
    d[1, 0] = 70.0  # beyond 65.535 m: clipped
    q = quantize_depth_mm(d)
    write_depth_png(tmp_path / "d.png", d)
    back = read_depth_png(tmp_path / "d.png")
    assert q.dtype == np.float32 and np.array_equal(q, back)
    assert np.array_equal(quantize_depth_mm(q), q)  # already in steps: unchanged
    assert (q[0, :4] == 0).all() and q[1, 0] == np.float32(65.535)
    assert np.abs(q[2:] - d[2:]).max() <= 0.0005 + 1e-6
