"""The depth components' config rules: each names its key, "depth.<component>.<key>: expected ..., got ..."."""

import numpy as np
import pytest

from byogg.depth.depth_anything_v2 import DepthAnythingV2Config
from byogg.depth.dinov2_dpt import Dinov2DptConfig
from byogg.depth.guided import guided_filter
from byogg.depth.sensor import SensorDepthConfig
from byogg.depth.tiny import TinyDepthConfig
from byogg.errors import ConfigError


@pytest.mark.parametrize(
    "cls, kwargs, what",
    [
        (TinyDepthConfig, {"input_size_wh": (16, 16)}, "depth.tiny.input_size_wh"),
        (TinyDepthConfig, {"threads": -1}, "depth.tiny.threads"),
        (TinyDepthConfig, {"guide_radius_px": 1.5}, "depth.tiny.guide_radius_px"),
        (TinyDepthConfig, {"guide_eps": 0.0}, "depth.tiny.guide_eps"),
        (TinyDepthConfig, {"min_depth_m": 3.0}, "depth.tiny.min_depth_m, max_depth_m"),
        (SensorDepthConfig, {"max_depth_m": 0.0}, "depth.sensor.min_depth_m, max_depth_m"),
        (SensorDepthConfig, {"min_valid_fraction": 1.0}, "depth.sensor.min_valid_fraction"),
        (Dinov2DptConfig, {"encoder": "vitx"}, "depth.dinov2_dpt.encoder"),
        (Dinov2DptConfig, {"num_register_tokens": 2}, "depth.dinov2_dpt.num_register_tokens"),
        (Dinov2DptConfig, {"patch_size": 8}, "depth.dinov2_dpt.patch_size"),
        (Dinov2DptConfig, {"input_hw": (480, 641)}, "depth.dinov2_dpt.input_hw"),
        (Dinov2DptConfig, {"input_hw": "big"}, "depth.dinov2_dpt.input_hw"),
        (Dinov2DptConfig, {"max_aspect_error": 1.0}, "depth.dinov2_dpt.max_aspect_error"),
        (Dinov2DptConfig, {"device": "gpu"}, "depth.dinov2_dpt.device"),
        (DepthAnythingV2Config, {"variant": "other"}, "depth.depth_anything_v2.variant"),
        (DepthAnythingV2Config, {"input_size": 10}, "depth.depth_anything_v2.input_size"),
        (DepthAnythingV2Config, {"variant": "relative", "disparity_scale": 0.0}, "depth.depth_anything_v2.disparity_scale"),
        (DepthAnythingV2Config, {"disparity_scale": 1.0}, "depth.depth_anything_v2.disparity_scale"),
    ],
)
def test_rules_name_the_key(cls, kwargs, what):
    with pytest.raises(ConfigError, match="^" + what.replace(".", r"\.") + ": expected .+, got "):
        cls(**kwargs)


def test_unbounded_max_depth_is_allowed():
    """An infinite upper bound means no upper bound (the rules accept it, as they always did)."""
    assert SensorDepthConfig(max_depth_m=float("inf")).max_depth_m == float("inf")
    assert TinyDepthConfig(max_depth_m=float("inf")).max_depth_m == float("inf")


def test_guided_filter_arguments():
    img = np.zeros((8, 8), np.float32)
    with pytest.raises(ConfigError, match=r"^guided_filter\.radius_px: expected an integer >= 1"):
        guided_filter(img, img, radius_px=0, eps=1e-3)
    with pytest.raises(ConfigError, match=r"^guided_filter\.eps: expected a finite number > 0"):
        guided_filter(img, img, radius_px=2, eps=0.0)
