"""A real camera for the synthetic world: motion blur, rolling shutter, vignetting, sensor noise,
auto-exposure, white balance, gamma and JPEG, applied to any renderer's sharp frames.

The interface (renderer-agnostic, stable): a renderer is a callable

    ``render(T_world_cam) -> rgb``

with ``T_world_cam`` a (4, 4) float64 camera-to-world pose of the OpenCV camera (x right, y down, z forward;
metres) in the renderer's own world frame, and ``rgb`` the (H, W, 3) uint8 sharp frame an ideal camera
sees from there (display-referred, gamma 2.2). :class:`CameraSimulator` takes the frames' poses (at
``t_k = k / fps``), renders sub-frame poses along the trajectory between them, and makes each frame in
order with :meth:`CameraSimulator.frame`. The depth and the labels of a sequence stay the clean render
at ``t_k``: these effects change only the colour image.

The chain, in the order light meets it (each with its parameter in :class:`CameraParams`):

1. exposure in time: each row integrates the scene over ``exposure_s``, rows read out over ``readout_s``
   (motion blur from the camera's own motion; rolling shutter; :mod:`.exposure`);
2. lens: cos^4 vignetting about the principal point (``vignetting``, the corner attenuation);
3. sensor: Poisson shot noise (``full_well_e``) and Gaussian read noise (``read_noise_e``) in linear
   intensity, the analogue gain of the auto-exposure (``ae_*``), saturation;
4. ISP: grey-world white-balance gains with lag and drift (``wb_*``), the camera's gamma (``gamma``),
   8 bits, JPEG (``jpeg_quality``).

:class:`CameraEffectsConfig` draws a :class:`CameraParams` per sequence from ranges; the presets
``"default"`` and ``"strong"`` are :data:`CAMERA_EFFECT_PRESETS` (``docs/synthetic.md`` tabulates them).
"""

from byogg.sim.camera_effects.camera import CameraSimulator, RenderFn
from byogg.sim.camera_effects.config import (
    CAMERA_EFFECT_PRESETS,
    CameraEffectsConfig,
    CameraParams,
    camera_effects_preset,
)
from byogg.sim.camera_effects.exposure import PoseTrack, image_motion_px, row_weights, subframe_count
from byogg.sim.camera_effects.sensor import (
    RENDER_GAMMA,
    decode_render,
    encode,
    jpeg_roundtrip,
    sensor_noise,
    vignetting_map,
)

__all__ = [
    "CameraSimulator",
    "RenderFn",
    "CameraParams",
    "CameraEffectsConfig",
    "CAMERA_EFFECT_PRESETS",
    "camera_effects_preset",
    "PoseTrack",
    "row_weights",
    "image_motion_px",
    "subframe_count",
    "RENDER_GAMMA",
    "decode_render",
    "encode",
    "jpeg_roundtrip",
    "sensor_noise",
    "vignetting_map",
]
