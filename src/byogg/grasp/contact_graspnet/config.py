"""Configuration of the ``contact_graspnet`` generator and of its network (no torch needed).

Defaults are those of NVIDIA's ``contact_graspnet/config.yaml`` (the ``scene_test_2048_bs3_hor_sigma_001``
architecture). The checkpoint folder's own ``config.yaml`` differs in two inference values,
``DATA.gripper_width: 0.085`` and ``TEST.second_thres: 0.18``; ``docs/grasps.md`` gives the settings that
reproduce it.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from byogg.errors import ConfigError
from byogg.validate import check_positive, check_range

__all__ = ["CGNArchitecture", "ContactGraspNetConfig", "OFFSET_BIN_EDGES_M", "CGN_WEIGHTS_SOURCE"]

OFFSET_BIN_EDGES_M: tuple[float, ...] = (
    0.0, 0.00794435329, 0.0158887021, 0.0238330509, 0.0317773996, 0.0397217484,
    0.0476660972, 0.055610446, 0.0635547948, 0.0714991435, 0.08,
)  # fmt: skip
"""Edges of the 10 width bins (``DATA.labels.offset_bins``), metres."""

CGN_WEIGHTS_SOURCE = (
    "NVIDIA's trained models (github.com/NVlabs/contact_graspnet README, 'Download Models and Data': "
    "checkpoints/scene_test_2048_bs3_hor_sigma_001), converted with "
    "`byogg convert contact-graspnet CKPT_DIR --out F.safetensors`"
)


@dataclass(frozen=True, slots=True, kw_only=True)
class CGNArchitecture:
    """The network's shape (``MODEL`` of the config; ``asymmetric_model: true``, no normals, separate heads).

    Attributes:
        sa_npoints: centres of the three multi-scale set-abstraction layers (``layer1..3``).
        sa_radii_m: ball radii per layer and scale, metres.
        sa_nsamples: neighbours per layer and scale.
        sa_mlps: MLP widths per layer and scale.
        sa_all_mlp: MLP of the global layer ``layer4`` (group all).
        fp_mlps: MLPs of ``fa_layer1..3`` (feature propagation l4->l3, l3->l2, l2->l1).
        head_width: width of the first 1x1 layer of each head.
        n_offset_bins: width classes of the offset head.
    """

    sa_npoints: tuple[int, int, int] = (2048, 512, 128)
    sa_radii_m: tuple[tuple[float, ...], ...] = ((0.02, 0.04, 0.08), (0.04, 0.08, 0.16), (0.08, 0.16, 0.32))
    sa_nsamples: tuple[tuple[int, ...], ...] = ((32, 64, 128), (64, 64, 128), (64, 64, 128))
    sa_mlps: tuple[tuple[tuple[int, ...], ...], ...] = (
        ((32, 32, 64), (64, 64, 128), (64, 96, 128)),
        ((64, 64, 128), (128, 128, 256), (128, 128, 256)),
        ((64, 64, 128), (128, 128, 256), (128, 128, 256)),
    )
    sa_all_mlp: tuple[int, ...] = (256, 512, 1024)
    fp_mlps: tuple[tuple[int, ...], ...] = ((256, 256), (256, 128), (128, 128, 128))
    head_width: int = 128
    n_offset_bins: int = 10

    def __post_init__(self) -> None:
        if len(self.sa_npoints) != 3 or len(self.sa_radii_m) != 3 or len(self.sa_nsamples) != 3 or len(self.sa_mlps) != 3:
            raise ConfigError("contact_graspnet.architecture: expected three set-abstraction layers")
        for i in range(3):
            if not (len(self.sa_radii_m[i]) == len(self.sa_nsamples[i]) == len(self.sa_mlps[i])):
                raise ConfigError(f"contact_graspnet.architecture: layer{i + 1} has unequal numbers of radii, nsamples, mlps")
        if len(self.fp_mlps) != 3:
            raise ConfigError("contact_graspnet.architecture: expected three feature-propagation layers")


@dataclass(frozen=True, slots=True, kw_only=True)
class ContactGraspNetConfig:
    """Parameters of the ``contact_graspnet`` generator (reference names in brackets).

    Attributes:
        weights: safetensors file from ``byogg convert contact-graspnet`` (NVIDIA's checkpoint).
        random_weights: seeded random weights instead (wiring tests only; its grasps are meaningless).
        seed: seed of ``random_weights``.
        device: "auto", "cpu", "cuda" or "cuda:N".
        num_points: points fed to the network [DATA.raw_num_points]; clouds are randomly sub- or
            over-sampled to it with the ``rng`` of ``generate``.
        z_range_m: keep points with ``z_min < z < z_max`` (camera frame) [inference --z_range].
        first_threshold: contacts above it enter the farthest-point selection [TEST.first_thres].
        second_threshold: the fill-up takes contacts above it [TEST.second_thres].
        max_farthest_points: grasps chosen by farthest-point sampling [TEST.max_farthest_points].
        num_grasps: total grasps [TEST.num_samples].
        gripper_width_m: largest opening [DATA.gripper_width]; widths are ``min(bin + extra, this)``.
        extra_opening_m: added to the predicted contact offset [TEST.extra_opening].
        bin_vals: "max" (bin centres, the last one the top edge) or "mean" (upper edges) [TEST.bin_vals].
        forward_passes: copies of the cloud in one batch (more contacts) [--forward_passes].
        chunk_elems: distances held at once in the ball queries (memory only).
        architecture: the network's shape (NVIDIA's by default).
    """

    weights: str = ""
    random_weights: bool = False
    seed: int = 0
    device: str = "auto"
    num_points: int = 20000
    z_range_m: tuple[float, float] = (0.2, 1.8)
    first_threshold: float = 0.23
    second_threshold: float = 0.19
    max_farthest_points: int = 150
    num_grasps: int = 200
    gripper_width_m: float = 0.08
    extra_opening_m: float = 0.005
    bin_vals: str = "max"
    forward_passes: int = 1
    chunk_elems: int = 1 << 22
    architecture: CGNArchitecture = field(default_factory=CGNArchitecture)

    def __post_init__(self) -> None:
        p = "grasps.contact_graspnet"
        for name in ("num_points", "max_farthest_points", "num_grasps", "forward_passes", "chunk_elems"):
            v = getattr(self, name)
            if not isinstance(v, int) or isinstance(v, bool) or v < 1:
                raise ConfigError(f"{p}.{name}: expected an integer >= 1, got {v!r}")
        if self.max_farthest_points > self.num_grasps:
            raise ConfigError(
                f"{p}.max_farthest_points: expected <= num_grasps ({self.num_grasps}), got {self.max_farthest_points}"
            )
        for name in ("first_threshold", "second_threshold"):
            check_range(f"{p}.{name}", getattr(self, name), 0.0, 1.0)
        check_positive(f"{p}.gripper_width_m", self.gripper_width_m)
        check_range(f"{p}.extra_opening_m", self.extra_opening_m, 0.0, self.gripper_width_m)
        z = tuple(self.z_range_m)
        if len(z) != 2 or not (0 <= z[0] < z[1]):
            raise ConfigError(f"{p}.z_range_m: expected (z_min, z_max) with 0 <= z_min < z_max, got {self.z_range_m!r}")
        if self.bin_vals not in ("max", "mean"):
            raise ConfigError(f"{p}.bin_vals: expected 'max' or 'mean', got {self.bin_vals!r}")
        if self.device not in ("auto", "cpu", "cuda") and not (self.device.startswith("cuda:") and self.device[5:].isdigit()):
            raise ConfigError(f"{p}.device: expected 'auto', 'cpu', 'cuda' or 'cuda:N', got {self.device!r}")
        if not isinstance(self.architecture, CGNArchitecture):
            raise ConfigError(f"{p}.architecture: expected a CGNArchitecture, got {type(self.architecture).__name__}")
