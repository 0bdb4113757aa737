"""Per-image camera effects: transfer curves, vignetting, sensor noise, the auto-exposure and white-balance
controllers, JPEG.

Images here are float32 linear intensity (H, W, 3) in [0, 1] (1 = saturation at unit gain) unless a
function says uint8. Rendered frames are taken as display-referred with gamma
:data:`RENDER_GAMMA` (the OpenGL renders are shaded straight into 8-bit values, which a monitor shows
with its 2.2 gamma), so :func:`decode_render` gives the scene's linear intensity and
:func:`encode` with the same gamma gives the render back bit for bit.

The noise model, the vignetting law and the controllers are written here with numpy (a few lines
each; no library has a camera model in this form); JPEG is OpenCV's (libjpeg).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import cv2
import numpy as np
from numpy.typing import NDArray

from byogg.geometry.camera import Intrinsics

__all__ = [
    "RENDER_GAMMA",
    "decode_render",
    "encode",
    "vignetting_map",
    "sensor_noise",
    "metering_weights",
    "jpeg_roundtrip",
    "AutoExposure",
    "AutoWhiteBalance",
]

F32 = NDArray[np.float32]
U8 = NDArray[np.uint8]

#: the gamma the rendered 8-bit frames are taken to be encoded with
RENDER_GAMMA = 2.2

_DECODE_LUT = ((np.arange(256, dtype=np.float64) / 255.0) ** RENDER_GAMMA).astype(np.float32)


def decode_render(rgb_u8: U8) -> F32:
    """(H, W, 3) uint8 rendered frame -> float32 linear intensity in [0, 1]."""
    return _DECODE_LUT[np.asarray(rgb_u8, dtype=np.uint8)]


def encode(linear: F32, gamma: float) -> U8:
    """Linear intensity (clipped to [0, 1]) -> uint8 with the transfer ``v = linear ** (1 / gamma)``, rounded."""
    x = np.clip(linear, 0.0, 1.0, dtype=np.float32)
    v = np.power(x, np.float32(1.0 / gamma)) * np.float32(255.0) + np.float32(0.5)
    return v.astype(np.uint8)


def vignetting_map(K: Intrinsics, corner_attenuation: float) -> F32:
    """(H, W) float32 relative illumination: 1 at the principal point, ``1 - corner_attenuation`` at the farthest
    image corner, falling as the cos^4 law of a lens whose corner field angle gives that attenuation.

    ``V(rho) = 1 / (1 + rho^2 tan^2 theta)^2`` with ``rho`` the distance from the principal point over the
    distance of the farthest corner and ``cos^4 theta = 1 - corner_attenuation``. Radial and monotone.
    """
    H, W = K.height_px, K.width_px
    if corner_attenuation <= 0.0:
        return np.ones((H, W), np.float32)
    v, u = np.mgrid[0:H, 0:W].astype(np.float64)
    r2 = (u - K.cx) ** 2 + (v - K.cy) ** 2
    corners = np.array([[0, 0], [W - 1, 0], [0, H - 1], [W - 1, H - 1]], np.float64)
    r2_max = float(((corners - [K.cx, K.cy]) ** 2).sum(1).max())
    tan2 = (1.0 - corner_attenuation) ** -0.5 - 1.0
    return (1.0 / (1.0 + (r2 / r2_max) * tan2) ** 2).astype(np.float32)


def sensor_noise(linear: F32, rng: np.random.Generator, *, full_well_e: float | None, read_noise_e: float,
                 gain: float = 1.0) -> F32:
    """Sensor and ADC: Poisson shot noise, Gaussian read noise, an analogue gain, saturation.

    ``out = clip(gain * (Poisson(linear * full_well_e) + Normal(0, read_noise_e)) / full_well_e, 0, 1)``: mean
    ``gain * linear``, variance ``gain^2 * (linear / full_well_e + (read_noise_e / full_well_e)^2)`` (before the
    clip). With ``full_well_e`` None the image is only scaled by the gain and clipped.

    Args:
        linear: (H, W, 3) float32 linear intensity at the sensor (>= 0).
        rng: the noise's random generator.
        full_well_e: photo-electrons at ``linear = 1``.
        read_noise_e: read noise standard deviation, electrons.
        gain: analogue gain.
    """
    x = np.clip(linear, 0.0, None)
    if full_well_e is None:
        return np.clip(x * np.float32(gain), 0.0, 1.0, dtype=np.float32)
    e = rng.poisson(x.astype(np.float64) * full_well_e).astype(np.float32)
    if read_noise_e > 0:
        e += rng.normal(0.0, read_noise_e, size=e.shape).astype(np.float32)
    return np.clip(e * np.float32(gain / full_well_e), 0.0, 1.0, dtype=np.float32)


def metering_weights(height_px: int, width_px: int) -> F32:
    """(H, W) float32 centre-weighted metering weights (a Gaussian of half the image half-diagonal), summing to 1."""
    v, u = np.mgrid[0:height_px, 0:width_px].astype(np.float32)
    rho2 = ((u - (width_px - 1) / 2) / (width_px / 2)) ** 2 + ((v - (height_px - 1) / 2) / (height_px / 2)) ** 2
    w = np.exp(-rho2 / (2 * 0.5**2))
    return (w / w.sum()).astype(np.float32)


def jpeg_roundtrip(rgb_u8: U8, quality: int) -> U8:
    """Encode as JPEG at ``quality`` (1..100, OpenCV's default 4:2:0 chroma subsampling) and decode again."""
    ok, buf = cv2.imencode(".jpg", cv2.cvtColor(rgb_u8, cv2.COLOR_RGB2BGR), [cv2.IMWRITE_JPEG_QUALITY, int(quality)])
    if not ok:  # pragma: no cover - OpenCV encodes every uint8 image
        raise RuntimeError("jpeg_roundtrip: OpenCV could not encode the frame")
    return cv2.cvtColor(cv2.imdecode(buf, cv2.IMREAD_COLOR), cv2.COLOR_BGR2RGB)


def _ou_step(x: float, sd: float, dt_s: float, tau_s: float, rng: np.random.Generator) -> float:
    """One step of an Ornstein-Uhlenbeck process with stationary standard deviation ``sd``."""
    a = float(np.exp(-dt_s / tau_s))
    return a * x + sd * float(np.sqrt(1.0 - a * a)) * float(rng.normal())


@dataclass
class AutoExposure:
    """An auto-exposure loop on the analogue gain: meter the output, correct a fraction of the log error, late.

    The gain of frame ``k + delay`` is ``gain_(k+delay-1) * (target_k / metered_k) ** rate``, clamped to the gain
    range, where ``metered_k`` is the centre-weighted mean linear luminance of frame ``k`` as output and
    ``log target_k`` wanders about ``log target`` (an Ornstein-Uhlenbeck process, ``drift`` its standard
    deviation). Frame 0 starts at the converged gain times ``exp(init_log_error)``.
    """

    target: float
    rate: float
    delay_frames: int
    drift: float
    gain_range: tuple[float, float]
    dt_s: float
    tau_s: float
    _queue: list[float] = field(default_factory=list)
    _log_drift: float = 0.0

    def start(self, unit_gain_mean: float, init_log_error: float) -> None:
        """Converge on frame 0 (its metered mean at unit gain), then apply the initial error."""
        g = self.target / max(unit_gain_mean, 1e-6) * float(np.exp(init_log_error))
        self._queue = [self._clamp(g)] * self.delay_frames

    def gain(self) -> float:
        """The gain of the frame being exposed now."""
        return self._queue[0]

    def update(self, metered_mean: float, rng: np.random.Generator) -> None:
        """Meter the frame just output; its correction reaches the frame ``delay`` frames later."""
        self._log_drift = _ou_step(self._log_drift, self.drift, self.dt_s, self.tau_s, rng)
        err = np.log(self.target) + self._log_drift - np.log(max(metered_mean, 1e-6))
        latest = self._queue[-1]
        self._queue = self._queue[1:] + [self._clamp(latest * float(np.exp(self.rate * err)))]

    def _clamp(self, g: float) -> float:
        return float(np.clip(g, *self.gain_range))


#: the white balance's reach: log gains along the warm-cool axis ((red - blue) / 2) and the green-magenta
#: tint axis ((red + blue) / 2) are clipped to these, the corrections a camera makes for real illuminants
WB_LOCUS_LOG_RANGE = 0.7
WB_TINT_LOG_RANGE = 0.15


@dataclass
class AutoWhiteBalance:
    """A grey-world white balance with lag and drift: red and blue gains relative to green.

    Each frame the estimate ``mean(G) / mean(C)`` (centre-weighted, of the frame before white balance), limited to
    illuminant-like corrections (:data:`WB_LOCUS_LOG_RANGE`, :data:`WB_TINT_LOG_RANGE`: a purple surface filling
    the view is not turned grey), pulls ``log gain_C`` by a fraction ``rate`` of its error; a slow wander
    (Ornstein-Uhlenbeck, standard deviation ``drift``) is added to each gain. Frame 0 starts at the estimate
    times ``exp(init_log_error)``.
    """

    rate: float
    drift: float
    dt_s: float
    tau_s: float
    _log_est: NDArray[np.float64] = field(default_factory=lambda: np.zeros(2))
    _log_drift: NDArray[np.float64] = field(default_factory=lambda: np.zeros(2))

    @staticmethod
    def estimate(raw_means_rgb: NDArray[np.float64]) -> NDArray[np.float64]:
        """(3,) channel means -> log (red, blue) grey-world gains."""
        m = np.maximum(np.asarray(raw_means_rgb, np.float64), 1e-6)
        lr, lb = np.log(m[1] / m[0]), np.log(m[1] / m[2])
        u = np.clip(0.5 * (lr - lb), -WB_LOCUS_LOG_RANGE, WB_LOCUS_LOG_RANGE)
        v = np.clip(0.5 * (lr + lb), -WB_TINT_LOG_RANGE, WB_TINT_LOG_RANGE)
        return np.array([v + u, v - u])

    def start(self, raw_means_rgb: NDArray[np.float64], init_log_error: tuple[float, float]) -> None:
        self._log_est = self.estimate(raw_means_rgb) + np.asarray(init_log_error, np.float64)
        self._log_drift = np.zeros(2)

    def gains(self) -> NDArray[np.float64]:
        """(3,) the (red, green, blue) gains of the frame being processed now."""
        lr, lb = self._log_est + self._log_drift
        return np.array([np.exp(lr), 1.0, np.exp(lb)])

    def update(self, raw_means_rgb: NDArray[np.float64], rng: np.random.Generator) -> None:
        self._log_est = self._log_est + self.rate * (self.estimate(raw_means_rgb) - self._log_est)
        self._log_drift = np.array([_ou_step(float(x), self.drift, self.dt_s, self.tau_s, rng) for x in self._log_drift])
