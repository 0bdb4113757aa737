"""Training configuration (TOML), e.g. ``configs/tiny_depth.toml``.

Sections: ``[model]`` (name, encoder frozen/finetune, decoder random/checkpoint, checkpoints, ``params``
for the model's own config), ``[data]`` (train/val folders, input size), ``[train]`` (epochs, batch,
lr, seed, ...), ``[loss]`` (:class:`~byogg.training.losses.DepthLossConfig`), ``[augment]``
(:class:`~byogg.training.data.AugmentConfig`), ``[eval]`` (the validation band).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from byogg.errors import ConfigError, InputError
from byogg.io.toml import dataclass_from_table, read_toml
from byogg.training.data import AugmentConfig
from byogg.training.losses import DepthLossConfig

__all__ = ["ModelSpec", "DataSpec", "OptimSpec", "TrainConfig", "load_train_config", "train_config_from_dict"]

MODELS = ("tiny", "dinov2_dpt")


@dataclass(frozen=True)
class ModelSpec:
    """Which network and how it starts (the paper's ablation axes).

    Attributes:
        name: ``"tiny"`` or ``"dinov2_dpt"``.
        encoder: ``"finetune"`` (trained) or ``"frozen"`` (kept fixed, in eval mode).
        decoder: ``"random"`` (fresh init) or ``"checkpoint"`` (from ``decoder_checkpoint``).
        encoder_checkpoint: optional file whose ``backbone.*`` weights start the encoder.
        decoder_checkpoint: file whose ``decode_head.*`` weights start the decoder (decoder = "checkpoint").
        params: keyword arguments of the model's config (e.g. :class:`~byogg.training.tiny_net.TinyNetConfig`).
    """

    name: str = "tiny"
    encoder: str = "finetune"
    decoder: str = "random"
    encoder_checkpoint: str = ""
    decoder_checkpoint: str = ""
    params: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if self.name not in MODELS:
            raise ConfigError(f"model.name: expected one of {list(MODELS)}, got {self.name!r}")
        if self.encoder not in ("finetune", "frozen"):
            raise ConfigError(f"model.encoder: expected 'finetune' or 'frozen', got {self.encoder!r}")
        if self.decoder not in ("random", "checkpoint"):
            raise ConfigError(f"model.decoder: expected 'random' or 'checkpoint', got {self.decoder!r}")
        if self.decoder == "checkpoint" and not self.decoder_checkpoint:
            raise ConfigError(
                "model.decoder = 'checkpoint' needs model.decoder_checkpoint (a file with decode_head.* weights)"
            )


@dataclass(frozen=True)
class DataSpec:
    """Data folders (``byogg synth depth-dataset`` layout) and the training input size.

    Attributes:
        train: training folder, or a list of folders of one camera, read in that order (``--data`` on the
            command line, repeatable, overrides it).
        val: validation folder (empty: no validation; best.pt then follows the training loss).
        input_size_wh: network input (width, height); images are resized to it.
        limit_train: use at most this many training images (0 = all).
        limit_val: at most this many validation images (0 = all).
    """

    train: str | tuple[str, ...] = ""
    val: str = ""
    input_size_wh: tuple[int, int] = (160, 120)
    limit_train: int = 0
    limit_val: int = 0

    def __post_init__(self) -> None:
        if not isinstance(self.train, str):
            folders = tuple(self.train)
            if not folders or not all(isinstance(f, str) and f for f in folders):
                raise ConfigError(f"data.train: expected a folder or a list of folders, got {self.train!r}")
            object.__setattr__(self, "train", folders[0] if len(folders) == 1 else folders)
        wh = tuple(int(v) for v in self.input_size_wh)
        if len(wh) != 2 or min(wh) < 32:
            raise ConfigError(f"data.input_size_wh: expected (width, height) >= 32, got {self.input_size_wh}")
        object.__setattr__(self, "input_size_wh", wh)
        if self.limit_train < 0 or self.limit_val < 0:
            raise ConfigError("data.limit_train / limit_val: expected >= 0")


@dataclass(frozen=True)
class OptimSpec:
    """The optimisation (AdamW, linear warm-up then cosine decay, per step).

    Attributes:
        epochs: passes over the training set.
        batch_size: images per step.
        lr: peak learning rate.
        encoder_lr_mult: learning-rate factor of the encoder (fine-tuning a pretrained one: < 1).
        weight_decay: AdamW weight decay.
        warmup_steps: linear warm-up steps.
        min_lr_ratio: final learning rate / peak.
        grad_clip: clip the gradient norm to this (0 = off).
        seed: seeds the initialisation, the data order and the augmentations.
        device: ``"auto"`` (CUDA when present), ``"cpu"`` or ``"cuda"``.
        num_threads: torch CPU threads (0 = torch's default).
        checkpoint_every_steps: also write last.pt every this many steps (0 = only per epoch).
        precision: ``"fp32"`` or ``"bf16"`` (autocast of the forward pass; the weights, the optimiser and
            the loss stay float32). On a CPU with AMX-BF16 (Sapphire Rapids and later) bf16 with
            ``channels_last`` made a tiny-net step 2.1x faster on 1 thread (0.15 vs 0.32 s, batch 16, 128x96).
        channels_last: NHWC memory format for the network and its input (faster convolutions on CPU).
    """

    epochs: int = 8
    batch_size: int = 16
    lr: float = 1e-3
    encoder_lr_mult: float = 1.0
    weight_decay: float = 1e-4
    warmup_steps: int = 200
    min_lr_ratio: float = 0.02
    grad_clip: float = 1.0
    seed: int = 0
    device: str = "auto"
    num_threads: int = 0
    checkpoint_every_steps: int = 200
    precision: str = "fp32"
    channels_last: bool = False

    def __post_init__(self) -> None:
        if self.precision not in ("fp32", "bf16"):
            raise ConfigError(f"train.precision: expected 'fp32' or 'bf16', got {self.precision!r}")
        if self.epochs < 1 or self.batch_size < 1:
            raise ConfigError(
                f"train: epochs and batch_size must be >= 1, got {self.epochs}, {self.batch_size}"
            )
        if not self.lr > 0 or self.encoder_lr_mult < 0 or self.weight_decay < 0:
            raise ConfigError("train: lr must be > 0, encoder_lr_mult and weight_decay >= 0")
        if self.warmup_steps < 0 or not 0 <= self.min_lr_ratio <= 1 or self.grad_clip < 0:
            raise ConfigError("train: warmup_steps >= 0, min_lr_ratio in [0, 1], grad_clip >= 0")
        if self.device not in ("auto", "cpu", "cuda"):
            raise ConfigError(f"train.device: expected 'auto', 'cpu' or 'cuda', got {self.device!r}")
        if self.num_threads < 0 or self.checkpoint_every_steps < 0:
            raise ConfigError("train: num_threads and checkpoint_every_steps must be >= 0")


@dataclass(frozen=True)
class TrainConfig:
    """A whole training recipe."""

    model: ModelSpec = field(default_factory=ModelSpec)
    data: DataSpec = field(default_factory=DataSpec)
    train: OptimSpec = field(default_factory=OptimSpec)
    loss: DepthLossConfig = field(default_factory=DepthLossConfig)
    augment: AugmentConfig = field(default_factory=AugmentConfig)
    eval_band_m: tuple[float, float] = (0.2, 2.0)

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)


def _section(cls: type, data: Any, where: str) -> Any:
    return cls() if data is None else dataclass_from_table(cls, data, where)


def train_config_from_dict(data: dict[str, Any]) -> TrainConfig:
    """Build a :class:`TrainConfig` from a parsed TOML/JSON dict (unknown keys are errors)."""
    allowed = {"model", "data", "train", "loss", "augment", "eval"}
    unknown = sorted(set(data) - allowed)
    if unknown:
        raise ConfigError(f"training config: unknown section(s) {unknown}; valid: {sorted(allowed)}")
    ev = data.get("eval") or {}
    if set(ev) - {"band_m"}:
        raise ConfigError(f"eval: unknown key(s) {sorted(set(ev) - {'band_m'})}; valid: ['band_m']")
    band = tuple(float(v) for v in ev.get("band_m", (0.2, 2.0)))
    if len(band) != 2 or not 0 < band[0] < band[1]:
        raise ConfigError(f"eval.band_m: expected [min, max] with 0 < min < max, got {list(band)}")
    return TrainConfig(
        model=_section(ModelSpec, data.get("model"), "model"),
        data=_section(DataSpec, data.get("data"), "data"),
        train=_section(OptimSpec, data.get("train"), "train"),
        loss=_section(DepthLossConfig, data.get("loss"), "loss"),
        augment=_section(AugmentConfig, data.get("augment"), "augment"),
        eval_band_m=band,  # type: ignore[arg-type]
    )


def load_train_config(path: str | Path) -> TrainConfig:
    """Read a TOML training config.

    Raises:
        InputError: missing or unparsable file. ConfigError: unknown keys or bad values.
    """
    data = read_toml(path, error=InputError)
    try:
        return train_config_from_dict(data)
    except ConfigError as exc:
        raise ConfigError(f"{path}: {exc}") from None
