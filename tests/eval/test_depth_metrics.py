import math

import numpy as np
import pytest

from byogg.errors import ConfigError, ShapeError
from byogg.eval.depth import DepthBand, aggregate_metrics, depth_metrics


def test_feature_hand_computed():
    gt = np.array([[1.0, 1.0], [0.5, 2.5]])  # 2.5 m is outside the default band (exclusive max 2.0)
    pred = np.array([[1.1, 0.5], [0.5, 1.0]])
    m = depth_metrics(pred, gt)
    # valid: 1.0 (pred 1.1), 1.0 (pred 0.5), 0.5 (pred 0.5)
    assert m["n_valid"] == 3
    ratios = np.array([1.1, 2.0, 1.0])
    assert m["delta1"] == pytest.approx(2 / 3)
    assert m["delta2"] == pytest.approx(2 / 3)  # 2.0 > 1.5625
    assert m["delta3"] == pytest.approx(2 / 3)  # 2.0 > 1.25**3 = 1.953
    assert m["delta3"] == pytest.approx(np.mean(ratios < 1.25**3))
    assert m["abs_rel"] == pytest.approx((0.1 + 0.5 + 0.0) / 3)
    assert m["sq_rel"] == pytest.approx((0.01 + 0.25 + 0.0) / 3)
    assert m["rmse"] == pytest.approx(math.sqrt((0.01 + 0.25) / 3))
    assert m["log10"] == pytest.approx((math.log10(1.1) + math.log10(2.0)) / 3)
    assert m["rmse_log"] == pytest.approx(math.sqrt((math.log(1.1) ** 2 + math.log(2.0) ** 2) / 3))


def test_delta3_threshold_and_clipping():
    gt = np.array([[1.0, 1.0, 1.0]])
    pred = np.array([[1.9, 0.0, 9.0]])  # 1.9 < 1.953; 0 (no prediction) -> clipped to 0.2; 9 -> 2.0
    m = depth_metrics(pred, gt)
    assert m["delta3"] == pytest.approx(1 / 3)
    assert m["abs_rel"] == pytest.approx((0.9 + 0.8 + 1.0) / 3)
    m2 = depth_metrics(pred, gt, DepthBand(0.1, 10.0))
    assert m2["abs_rel"] == pytest.approx((0.9 + 0.9 + 8.0) / 3)


def test_perfect_and_empty():
    gt = np.random.default_rng(0).uniform(0.3, 1.7, (8, 9))  # 1.1 x stays inside the band
    m = depth_metrics(gt.copy(), gt)
    assert m["delta1"] == 1.0 and m["abs_rel"] == 0.0 and m["rmse"] == 0.0 and m["log10"] == 0.0
    e = depth_metrics(gt, np.zeros_like(gt))
    assert e["n_valid"] == 0 and math.isnan(e["delta1"])
    agg = aggregate_metrics([m, e, depth_metrics(1.1 * gt, gt)])
    assert agg["n_images"] == 2
    assert agg["abs_rel"] == pytest.approx(0.05)
    assert agg["n_pixels"] == 2 * 72


def test_exception():
    with pytest.raises(ShapeError, match="one size"):
        depth_metrics(np.ones((2, 3)), np.ones((3, 2)))
    with pytest.raises(ConfigError, match="band"):
        DepthBand(2.0, 1.0)


def test_scale_ratio_is_the_median_gt_over_pred_and_aggregates_by_median():
    gt = np.array([[1.0, 1.0, 1.5, 0.5]])
    pred = np.array([[0.5, 0.8, 1.0, 0.5]])  # gt / pred: 2.0, 1.25, 1.5, 1.0 -> median 1.375
    assert depth_metrics(pred, gt)["scale_ratio"] == pytest.approx(1.375)
    rows = [depth_metrics(gt / s, gt) for s in (1.0, 1.1, 1.8)]  # each image's ratio exactly s
    agg = aggregate_metrics(rows)
    assert agg["scale_ratio"] == pytest.approx(1.1)  # the median of the images, not their mean (1.3)
    assert agg["abs_rel"] == pytest.approx(np.mean([r["abs_rel"] for r in rows]))
