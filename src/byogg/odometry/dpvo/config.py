"""Configuration of the ``dpvo`` odometry (no torch needed).

Defaults are the operating point of the DPVO authors' ``config/default.yaml``, which the BYOGG
authors also run: 96 patches per frame, removal window 22, optimisation window 10, patch lifetime
13, keyframe index 4, keyframe threshold 15 px, the damped-linear motion model (damping 0.5) and a
buffer of 120 frames; the metric scale pools D0 4x4 (to DPVO's feature resolution, as the BYOGG authors) and uses
the 0.2-1.2 m band.
"""

from __future__ import annotations

from dataclasses import dataclass

from byogg.errors import ConfigError
from byogg.validate import check_bool, check_int, check_one_of, check_pair, check_positive

__all__ = ["DPVOConfig", "DPVO_WEIGHTS_SOURCE", "DPVO_LAYOUT"]

DPVO_WEIGHTS_SOURCE = (
    "the DPVO repository's models.zip (github.com/princeton-vl/DPVO README, download_models_and_data.sh: "
    "dpvo.pth), or the BYOGG authors' weights zip (github.com/hsp-iit/byogg README, get-weights.sh)"
)
DPVO_LAYOUT = (
    "DPVO's dpvo.pth: a torch state dict of VONet (keys module.patchify.{fnet,inet}.*, module.update.*; "
    "module.update.lmbda is dropped)"
)


@dataclass(frozen=True, slots=True, kw_only=True)
class DPVOConfig:
    """Parameters of the ``dpvo`` odometry (the reference's names in brackets).

    Attributes:
        weights: path of DPVO's ``dpvo.pth`` (see ``DPVO_WEIGHTS_SOURCE``).
        random_weights: seeded random weights instead (wiring tests only; its poses are meaningless).
        device: "auto" (CUDA when available), "cpu", "cuda" or "cuda:N".
        threads: CPU threads for torch (the reference sets 2); 0 leaves torch's setting.
        mixed_precision: float16 autocast of the networks on CUDA [MIXED_PRECISION]; the CPU runs float32.
        patches_per_frame: patches sampled per frame [PATCHES_PER_FRAME].
        removal_window: edges whose patch is older than this many frames are dropped [REMOVAL_WINDOW].
        optimization_window: poses optimised by the local bundle adjustment [OPTIMIZATION_WINDOW].
        patch_lifetime: frames a patch is connected to [PATCH_LIFETIME].
        keyframe_index: the candidate for removal is this many frames behind the newest [KEYFRAME_INDEX].
        keyframe_thresh_px: mean flow (1/4 resolution px) under which the candidate is removed [KEYFRAME_THRESH].
        buffer_size: most keyframes held [BUFFER_SIZE]; a longer approach is an error of the run.
        motion_model: "damped_linear" or "constant" [MOTION_MODEL].
        motion_damping: damping of the damped-linear model [MOTION_DAMPING].
        init_frames: accepted frames before the first optimisation (the reference's 8).
        init_iterations: update iterations at initialisation (the reference's 12).
        motion_probe_px: before initialisation a frame is kept only when the median flow the update
            operator proposes is at least this (1/4 resolution px; the reference's 2.0).
        seed: seed of the patch centres, of the initial random depths and of ``random_weights``.
        scale_band_m: ``(near, far)`` depth band of the patches used for the scale, metres.
        scale_min_patches: fewest F0 patches in the band for a scale.
        scale_mode: "init": the scale of F0's patches once, when DPVO initialises (the paper);
            "f0_active": re-estimated after every update while F0's patches are still optimised.
    """

    weights: str = ""
    random_weights: bool = False
    device: str = "auto"
    threads: int = 2
    mixed_precision: bool = True
    patches_per_frame: int = 96
    removal_window: int = 22
    optimization_window: int = 10
    patch_lifetime: int = 13
    keyframe_index: int = 4
    keyframe_thresh_px: float = 15.0
    buffer_size: int = 120
    motion_model: str = "damped_linear"
    motion_damping: float = 0.5
    init_frames: int = 8
    init_iterations: int = 12
    motion_probe_px: float = 2.0
    seed: int = 0
    scale_band_m: tuple[float, float] = (0.2, 1.2)
    scale_min_patches: int = 1
    scale_mode: str = "init"

    def __post_init__(self) -> None:
        p = "odometry.dpvo."
        if not isinstance(self.weights, str):
            raise ConfigError(f"{p}weights: expected a path string, got {self.weights!r}")
        if not isinstance(self.device, str) or not (
            self.device in ("auto", "cpu", "cuda") or self.device.startswith("cuda:")
        ):
            raise ConfigError(f"{p}device: expected 'auto', 'cpu', 'cuda' or 'cuda:N', got {self.device!r}")
        check_int(p + "threads", self.threads, min_value=0)
        check_bool(p + "random_weights", self.random_weights)
        check_bool(p + "mixed_precision", self.mixed_precision)
        check_int(p + "patches_per_frame", self.patches_per_frame, min_value=1)
        check_int(p + "removal_window", self.removal_window, min_value=2)
        check_int(p + "optimization_window", self.optimization_window, min_value=2)
        check_int(p + "patch_lifetime", self.patch_lifetime, min_value=1)
        check_int(p + "keyframe_index", self.keyframe_index, min_value=2)
        check_positive(p + "keyframe_thresh_px", self.keyframe_thresh_px, allow_zero=True)
        check_int(p + "buffer_size", self.buffer_size, min_value=self.init_frames + 2)
        check_one_of(p + "motion_model", self.motion_model, ("damped_linear", "constant"))
        check_positive(p + "motion_damping", self.motion_damping, allow_zero=True)
        check_int(p + "init_frames", self.init_frames, min_value=self.keyframe_index + 2)
        check_int(p + "init_iterations", self.init_iterations, min_value=1)
        check_positive(p + "motion_probe_px", self.motion_probe_px, allow_zero=True)
        check_int(p + "seed", self.seed, min_value=0)
        check_pair(p + "scale_band_m", self.scale_band_m, lo=0.0, strict=True, unit="metres")
        check_int(p + "scale_min_patches", self.scale_min_patches, min_value=1)
        check_one_of(p + "scale_mode", self.scale_mode, ("init", "f0_active"))
