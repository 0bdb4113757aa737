"""The ``sensor`` depth estimator: the sequence's own recorded depth (RGB-D cameras, simulation)."""

from __future__ import annotations

from dataclasses import dataclass

from byogg.depth.base import DEPTH
from byogg.errors import InputError
from byogg.types import DepthMap, RgbFrame
from byogg.validate import check_range, fail

__all__ = ["SensorDepthConfig", "SensorDepth"]


@dataclass(frozen=True, slots=True)
class SensorDepthConfig:
    """Validity band of recorded depth.

    Attributes:
        min_depth_m: values at or below are invalid (0 = no value in the file format).
        max_depth_m: values above are invalid (the authors' network predicts at most 2 m).
        min_valid_fraction: a frame with fewer valid pixels is rejected as bad input.
    """

    min_depth_m: float = 0.01
    max_depth_m: float = 2.0
    min_valid_fraction: float = 0.01

    def __post_init__(self) -> None:
        if not (0 <= self.min_depth_m < self.max_depth_m):  # max_depth_m may be inf (no upper bound)
            fail("depth.sensor.min_depth_m, max_depth_m", "0 <= min < max", (self.min_depth_m, self.max_depth_m))
        check_range("depth.sensor.min_valid_fraction", self.min_valid_fraction, 0.0, 1.0, hi_open=True)


class SensorDepth:
    """Returns the frame's sensor depth, masked to the validity band."""

    def __init__(self, cfg: SensorDepthConfig | None = None) -> None:
        self.cfg = cfg or SensorDepthConfig()

    def predict(self, frame: RgbFrame) -> DepthMap:
        """Depth of ``frame`` from its ``depth_sensor_m``.

        Raises:
            InputError: the frame has no recorded depth, or (almost) no valid values.
        """
        if frame.depth_sensor_m is None:
            raise InputError(
                f"frame {frame.index}: the 'sensor' depth estimator needs recorded depth (depth/ folder); "
                "choose a monocular model with --depth"
            )
        d = DepthMap.from_raw(frame.depth_sensor_m, frame.intrinsics, min_m=self.cfg.min_depth_m, max_m=self.cfg.max_depth_m)
        if d.valid_fraction < max(self.cfg.min_valid_fraction, 1e-9):
            raise InputError(
                f"frame {frame.index}: recorded depth has no usable values ({100 * d.valid_fraction:.2f}% in "
                f"{self.cfg.min_depth_m}-{self.cfg.max_depth_m} m; all zero or NaN?)"
            )
        return d


@DEPTH.register("sensor", config=SensorDepthConfig, summary="the sequence's recorded depth (RGB-D camera or simulation)")
def _make_sensor(cfg: SensorDepthConfig) -> SensorDepth:
    return SensorDepth(cfg)
