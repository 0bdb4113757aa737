"""The guided filter (He et al. 2010) against its equations, and its use in the ``tiny`` depth."""

import numpy as np
import pytest

from byogg.depth.guided import grey_guide, guided_filter
from byogg.depth.tiny import TinyDepth, TinyDepthConfig
from byogg.errors import ConfigError, InputError
from byogg.geometry.camera import HANNES_640x480


def _windows_mean(x: np.ndarray, r: int, fn) -> np.ndarray:
    """``fn`` of every (2r + 1)^2 window, borders reflected as OpenCV's BORDER_REFLECT (numpy 'symmetric')."""
    xp = np.pad(x, r, mode="symmetric")
    out = np.empty(x.shape, np.float64)
    for i in range(x.shape[0]):
        for j in range(x.shape[1]):
            out[i, j] = fn(xp[i : i + 2 * r + 1, j : j + 2 * r + 1])
    return out


def _guided_by_the_equations(I: np.ndarray, p: np.ndarray, r: int, eps: float) -> np.ndarray:  # noqa: E741
    """He et al. eqs. (7), (8), (6), window by window, in float64."""
    Ip = np.pad(I, r, mode="symmetric")
    pp = np.pad(p, r, mode="symmetric")
    a = np.empty(I.shape)
    b = np.empty(I.shape)
    for i in range(I.shape[0]):
        for j in range(I.shape[1]):
            wi = Ip[i : i + 2 * r + 1, j : j + 2 * r + 1].astype(np.float64)
            wp = pp[i : i + 2 * r + 1, j : j + 2 * r + 1].astype(np.float64)
            a[i, j] = ((wi * wp).mean() - wi.mean() * wp.mean()) / (wi.var() + eps)
            b[i, j] = wp.mean() - a[i, j] * wi.mean()
    return _windows_mean(a, r, np.mean) * I + _windows_mean(b, r, np.mean)


@pytest.mark.parametrize(("r", "eps"), [(1, 1e-3), (2, 1e-2), (3, 1e-4)])
def test_guided_filter_matches_the_equations(r, eps):
    rng = np.random.default_rng(r)
    I = rng.random((13, 17)).astype(np.float32)  # noqa: E741
    p = (0.5 + rng.random((13, 17))).astype(np.float32)
    q = guided_filter(I, p, r, eps)
    assert q.dtype == np.float32 and q.shape == p.shape
    np.testing.assert_allclose(q, _guided_by_the_equations(I, p, r, eps), atol=2e-5)


def test_guided_filter_sharpens_a_smeared_depth_edge():
    """An object edge in the image, the depth ramping across it (an upsampled prediction): the filtered depth
    jumps where the image's edge is (it does not remove the smear: the mean error near the edge stays about
    the same); a flat image leaves the depth a local mean (no texture is invented)."""
    h, w = 40, 60
    x = np.arange(w)
    guide = np.where(x < 30, 0.8, 0.2).astype(np.float32)[None].repeat(h, 0)  # object left, table right
    ramp = np.clip(0.40 + 0.10 * (x - 26) / 8, 0.40, 0.50).astype(np.float32)[None].repeat(h, 0)
    q = guided_filter(guide, ramp, 4, 1e-3)
    step_in, step_out = np.diff(ramp[0]), np.diff(q[0])
    assert int(np.argmax(step_out)) == 29  # the depth now jumps where the image does (between x 29 and 30)
    assert step_out[29] > 3 * step_in.max()
    flat = guided_filter(np.full((h, w), 0.5, np.float32), ramp, 4, 1e-3)
    twice_mean = _windows_mean(
        _windows_mean(ramp, 4, np.mean), 4, np.mean
    )  # a = 0, b = mean(p): two box means
    np.testing.assert_allclose(flat, twice_mean, atol=1e-5)


def test_guided_filter_bad_input():
    a = np.zeros((8, 8), np.float32)
    with pytest.raises(InputError, match="one shape"):
        guided_filter(a, np.zeros((8, 9), np.float32), 2, 1e-3)
    with pytest.raises(InputError, match="one shape"):
        guided_filter(np.zeros((8, 8, 3), np.float32), np.zeros((8, 8, 3), np.float32), 2, 1e-3)
    with pytest.raises(ConfigError, match="radius_px"):
        guided_filter(a, a, 0, 1e-3)
    with pytest.raises(ConfigError, match="eps"):
        guided_filter(a, a, 2, 0.0)


def test_tiny_guided_refinement_is_the_filter_of_the_plain_prediction():
    K = HANNES_640x480.scaled(320, 240)
    img = np.random.default_rng(0).integers(0, 255, (240, 320, 3), dtype=np.uint8)
    plain = TinyDepth(TinyDepthConfig(warmup=False)).predict_array(img, K)
    est = TinyDepth(TinyDepthConfig(warmup=False, guide_radius_px=4, guide_eps=1e-3))
    refined = est.predict_array(img, K)
    assert not np.allclose(refined, plain)
    np.testing.assert_allclose(refined, guided_filter(grey_guide(img), plain, 4, 1e-3), rtol=1e-5, atol=1e-6)


def test_tiny_guide_config_errors():
    with pytest.raises(ConfigError, match="guide_radius_px"):
        TinyDepthConfig(guide_radius_px=-1)
    with pytest.raises(ConfigError, match="guide_radius_px"):
        TinyDepthConfig(guide_radius_px=2.5)
    with pytest.raises(ConfigError, match="guide_eps"):
        TinyDepthConfig(guide_eps=0.0)
