"""What a camera does to the image: the parameters of one camera, their presets and their per-sequence draw.

:class:`CameraParams` holds the values of one camera (one sequence); :class:`CameraEffectsConfig`
holds the ranges they are drawn from, with the presets ``"default"`` (a decent palm camera indoors,
a hand moving at reach speed) and ``"strong"`` (a cheap camera in a dim room). Every effect has a
neutral value (:meth:`CameraParams.neutral`) at which it leaves the image as rendered.

Units: seconds, photo-electrons, linear intensity in [0, 1] (1 = the sensor's saturation at unit
gain); a log gain is a natural logarithm; a drift is the standard deviation of a log gain's
stationary wander (an Ornstein-Uhlenbeck process with time constant ``DRIFT_TAU_S``).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, fields, replace
from typing import Any

import numpy as np

from byogg.validate import check_bool, check_int, check_one_of, check_pair, check_positive, check_range, fail

__all__ = ["CameraParams", "CameraEffectsConfig", "CAMERA_EFFECT_PRESETS", "DRIFT_TAU_S", "camera_effects_preset"]

#: time constant of the auto-exposure target's and the white balance's slow wander (seconds)
DRIFT_TAU_S = 2.0


@dataclass(frozen=True)
class CameraParams:
    """The values of one camera, for one sequence.

    Attributes:
        exposure_s: exposure time of one row (0 = an instantaneous, sharp frame). Motion blur comes from the
            camera's motion during it.
        readout_s: rolling-shutter readout time, first row to last (0 = global shutter); < one frame period.
        full_well_e: photo-electrons at saturation at unit gain (None = no shot noise). Shot noise has variance
            ``intensity / full_well_e`` in linear intensity at unit gain.
        read_noise_e: read noise, standard deviation in electrons (0 = none).
        gamma: the camera's output transfer: encoded = linear ** (1 / gamma).
        vignetting: relative attenuation at the image corners, in [0, 1) (0 = none), a cos^4 falloff about the
            principal point.
        jpeg_quality: JPEG quality 1..100 of the camera's stream (None = no compression).
        auto_exposure: an auto-exposure controller sets the analogue gain (else the gain is 1).
        ae_target: the linear mean brightness (centre-weighted) the auto-exposure steers to.
        ae_rate: fraction of the log brightness error corrected per frame (0..1).
        ae_delay_frames: frames between a frame's metering and the gain it sets (>= 1).
        ae_drift: stationary standard deviation of the target's slow log wander.
        ae_init_log_error: log error of the gain at frame 0 from the converged one.
        ae_gain_range: least and most analogue gain.
        auto_white_balance: a grey-world white balance sets the red and blue gains (else they are 1).
        wb_rate: fraction of the log white-balance error corrected per frame (0..1).
        wb_drift: stationary standard deviation of the red and blue gains' slow log wander.
        wb_init_log_error: (red, blue) log error of the gains at frame 0 from the grey-world estimate.
        subframe_step_px: most image motion between two sub-frame renders of one exposure.
        max_subframes: most renders per frame (blur and rolling shutter).
    """

    exposure_s: float = 0.0
    readout_s: float = 0.0
    full_well_e: float | None = None
    read_noise_e: float = 0.0
    gamma: float = 2.2
    vignetting: float = 0.0
    jpeg_quality: int | None = None
    auto_exposure: bool = False
    ae_target: float = 0.18
    ae_rate: float = 0.2
    ae_delay_frames: int = 1
    ae_drift: float = 0.0
    ae_init_log_error: float = 0.0
    ae_gain_range: tuple[float, float] = (0.25, 8.0)
    auto_white_balance: bool = False
    wb_rate: float = 0.05
    wb_drift: float = 0.0
    wb_init_log_error: tuple[float, float] = (0.0, 0.0)
    subframe_step_px: float = 1.0
    max_subframes: int = 16

    def __post_init__(self) -> None:
        check_positive("exposure_s", self.exposure_s, allow_zero=True)
        check_positive("readout_s", self.readout_s, allow_zero=True)
        if self.full_well_e is not None:
            check_positive("full_well_e", self.full_well_e)
        check_positive("read_noise_e", self.read_noise_e, allow_zero=True)
        if self.read_noise_e > 0 and self.full_well_e is None:
            fail("read_noise_e", "0 when full_well_e is None (the read noise is in electrons)", self.read_noise_e)
        check_range("gamma", self.gamma, 1.0, 3.5)
        check_range("vignetting", self.vignetting, 0.0, 1.0, hi_open=True)
        if self.jpeg_quality is not None:
            check_int("jpeg_quality", self.jpeg_quality, min_value=1, max_value=100)
        check_bool("auto_exposure", self.auto_exposure)
        check_range("ae_target", self.ae_target, 0.0, 1.0, lo_open=True, hi_open=True)
        check_range("ae_rate", self.ae_rate, 0.0, 1.0)
        check_int("ae_delay_frames", self.ae_delay_frames, min_value=1, max_value=10)
        check_positive("ae_drift", self.ae_drift, allow_zero=True)
        check_pair("ae_gain_range", self.ae_gain_range, lo=0.0)
        check_positive("ae_gain_range[0]", self.ae_gain_range[0])
        check_bool("auto_white_balance", self.auto_white_balance)
        check_range("wb_rate", self.wb_rate, 0.0, 1.0)
        check_positive("wb_drift", self.wb_drift, allow_zero=True)
        if len(self.wb_init_log_error) != 2:
            fail("wb_init_log_error", "(red, blue)", self.wb_init_log_error)
        check_positive("subframe_step_px", self.subframe_step_px)
        check_int("max_subframes", self.max_subframes, min_value=1, max_value=256)

    @classmethod
    def neutral(cls) -> CameraParams:
        """Every effect off: the camera returns the rendered frame unchanged."""
        return cls()

    def check_fps(self, fps: float) -> None:
        """ConfigError unless the readout fits in one frame period."""
        if self.readout_s >= 1.0 / fps:
            fail("readout_s", f"< one frame period ({1.0 / fps:.4f} s at {fps:g} fps)", self.readout_s)

    def as_dict(self) -> dict[str, Any]:
        """The values as plain data (meta.json ``camera_effects``)."""
        d = asdict(self)
        d["ae_gain_range"] = list(self.ae_gain_range)
        d["wb_init_log_error"] = list(self.wb_init_log_error)
        return d


_Range = tuple[float, float]


@dataclass(frozen=True)
class CameraEffectsConfig:
    """Ranges the values of :class:`CameraParams` are drawn from, uniformly, once per sequence.

    Attributes:
        preset: the name of the table these ranges came from (recorded in meta.json).
        exposure_s: exposure time range.
        rolling_shutter: draw a readout time (else global shutter).
        readout_s: readout time range.
        full_well_e: photo-electrons at saturation (drawn log-uniformly).
        read_noise_e: read noise range, electrons.
        gamma: transfer gamma range.
        vignetting: corner attenuation range.
        jpeg_quality: JPEG quality range (inclusive integers); None = no compression.
        ae_rate: auto-exposure correction per frame.
        ae_delay_frames: metering-to-gain delay (inclusive integers).
        ae_drift: target wander.
        ae_init_log_error_sd: standard deviation of the frame-0 gain's log error.
        wb_rate: white-balance correction per frame.
        wb_drift: red / blue gain wander.
        wb_init_log_error_sd: standard deviation of the frame-0 red / blue gains' log error.
        max_subframes: most renders per frame.
    """

    preset: str = "default"
    exposure_s: _Range = (0.004, 0.016)
    rolling_shutter: bool = True
    readout_s: _Range = (0.010, 0.025)
    full_well_e: _Range = (800.0, 4000.0)
    read_noise_e: _Range = (1.5, 4.0)
    gamma: _Range = (2.0, 2.4)
    vignetting: _Range = (0.15, 0.4)
    jpeg_quality: tuple[int, int] | None = (75, 95)
    ae_rate: _Range = (0.1, 0.3)
    ae_delay_frames: tuple[int, int] = (1, 2)
    ae_drift: _Range = (0.02, 0.06)
    ae_init_log_error_sd: float = 0.05
    wb_rate: _Range = (0.02, 0.1)
    wb_drift: _Range = (0.01, 0.03)
    wb_init_log_error_sd: float = 0.03
    max_subframes: int = 16

    def __post_init__(self) -> None:
        for f in fields(self):
            v = getattr(self, f.name)
            if isinstance(v, tuple):
                check_pair(f.name, v, lo=0.0)
        check_range("vignetting", self.vignetting[1], 0.0, 1.0, hi_open=True)
        check_range("gamma", self.gamma[0], 1.0, 3.5)
        check_range("gamma", self.gamma[1], 1.0, 3.5)
        check_positive("full_well_e", self.full_well_e[0])
        if self.jpeg_quality is not None:
            check_int("jpeg_quality", self.jpeg_quality[0], min_value=1, max_value=100)
            check_int("jpeg_quality", self.jpeg_quality[1], min_value=1, max_value=100)
        check_int("ae_delay_frames", self.ae_delay_frames[0], min_value=1, max_value=10)
        check_range("ae_rate", self.ae_rate[1], 0.0, 1.0)
        check_range("wb_rate", self.wb_rate[1], 0.0, 1.0)
        check_positive("ae_init_log_error_sd", self.ae_init_log_error_sd, allow_zero=True)
        check_positive("wb_init_log_error_sd", self.wb_init_log_error_sd, allow_zero=True)
        check_int("max_subframes", self.max_subframes, min_value=1, max_value=256)

    def draw(self, rng: np.random.Generator) -> CameraParams:
        """One camera: every value drawn from its range (a fixed order of draws, so a seed fixes them all)."""

        def u(r: _Range) -> float:
            return float(rng.uniform(r[0], r[1]))

        exposure = u(self.exposure_s)
        readout = u(self.readout_s)
        full_well = float(np.exp(rng.uniform(np.log(self.full_well_e[0]), np.log(self.full_well_e[1]))))
        read = u(self.read_noise_e)
        gamma = u(self.gamma)
        vig = u(self.vignetting)
        q = int(rng.integers(self.jpeg_quality[0], self.jpeg_quality[1] + 1)) if self.jpeg_quality else None
        ae_rate = u(self.ae_rate)
        ae_delay = int(rng.integers(self.ae_delay_frames[0], self.ae_delay_frames[1] + 1))
        ae_drift = u(self.ae_drift)
        ae_err = float(rng.normal(0.0, self.ae_init_log_error_sd))
        wb_rate = u(self.wb_rate)
        wb_drift = u(self.wb_drift)
        wb_err = rng.normal(0.0, self.wb_init_log_error_sd, 2)
        return CameraParams(
            exposure_s=exposure, readout_s=readout if self.rolling_shutter else 0.0, full_well_e=full_well,
            read_noise_e=read, gamma=gamma, vignetting=vig, jpeg_quality=q, auto_exposure=True,
            ae_rate=ae_rate, ae_delay_frames=ae_delay, ae_drift=ae_drift, ae_init_log_error=ae_err,
            auto_white_balance=True, wb_rate=wb_rate, wb_drift=wb_drift,
            wb_init_log_error=(float(wb_err[0]), float(wb_err[1])), max_subframes=self.max_subframes,
        )


#: The preset tables of ``byogg synth sequences --camera-effects`` ("off" is no effect at all).
CAMERA_EFFECT_PRESETS: dict[str, CameraEffectsConfig] = {
    "default": CameraEffectsConfig(),
    "strong": CameraEffectsConfig(
        preset="strong", exposure_s=(0.015, 0.030), readout_s=(0.020, 0.030), full_well_e=(150.0, 600.0),
        read_noise_e=(3.0, 8.0), gamma=(1.8, 2.6), vignetting=(0.4, 0.65), jpeg_quality=(40, 70),
        ae_rate=(0.05, 0.15), ae_delay_frames=(2, 3), ae_drift=(0.08, 0.15), ae_init_log_error_sd=0.2,
        wb_rate=(0.01, 0.05), wb_drift=(0.03, 0.06), wb_init_log_error_sd=0.08, max_subframes=24,
    ),
}


def camera_effects_preset(name: str, **changes: Any) -> CameraEffectsConfig | None:
    """The preset ``name`` (``"off"`` -> None), with fields changed by ``changes``."""
    check_one_of("camera_effects", name, ("off", *CAMERA_EFFECT_PRESETS))
    if name == "off":
        if changes:
            fail("camera_effects", "no changes to 'off'", changes)
        return None
    return replace(CAMERA_EFFECT_PRESETS[name], **changes)
