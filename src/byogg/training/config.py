"""Training configuration (TOML), e.g. ``configs/tiny_depth_stage12.toml``; plain data (no torch).

Sections: ``[model]`` (name, encoder frozen/finetune, decoder random/checkpoint, checkpoints, ``params``
for the model's own config), ``[data]`` (train/val folders, input size), ``[train]`` (epochs, batch,
lr, seed, ...), ``[loss]`` (:class:`DepthLossConfig`, the weights of
:class:`byogg.training.losses.DepthLoss`), ``[augment]`` (:class:`~byogg.training.data.AugmentConfig`),
``[eval]`` (the validation band). Any key can be overridden with a dotted ``--set``
(``train.epochs=2``); :func:`train_config_table` is the inverse of :func:`train_config_from_dict`,
the ``config.toml`` a run folder holds.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Iterable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from byogg.errors import ConfigError, InputError
from byogg.io.toml import apply_overrides, dataclass_from_table, read_toml, to_table
from byogg.training.data import AugmentConfig
from byogg.validate import check_int, check_one_of, check_positive, check_unit_interval, fail

__all__ = [
    "DepthLossConfig",
    "ModelSpec",
    "DataSpec",
    "OptimSpec",
    "TrainConfig",
    "load_train_config",
    "train_config_from_dict",
    "train_config_table",
]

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
        check_one_of("model.name", self.name, MODELS)
        check_one_of("model.encoder", self.encoder, ("finetune", "frozen"))
        check_one_of("model.decoder", self.decoder, ("random", "checkpoint"))
        if self.decoder == "checkpoint" and not self.decoder_checkpoint:
            fail(
                "model.decoder_checkpoint",
                "a file with decode_head.* weights when model.decoder = 'checkpoint'",
                self.decoder_checkpoint,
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
                fail("data.train", "a folder or a list of folders", self.train)
            object.__setattr__(self, "train", folders[0] if len(folders) == 1 else folders)
        wh = tuple(int(v) for v in self.input_size_wh)
        if len(wh) != 2 or min(wh) < 32:
            fail("data.input_size_wh", "(width, height) >= 32", self.input_size_wh)
        object.__setattr__(self, "input_size_wh", wh)
        check_int("data.limit_train", self.limit_train, min_value=0)
        check_int("data.limit_val", self.limit_val, min_value=0)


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
        check_one_of("train.precision", self.precision, ("fp32", "bf16"))
        check_int("train.epochs", self.epochs, min_value=1)
        check_int("train.batch_size", self.batch_size, min_value=1)
        check_positive("train.lr", self.lr)
        check_positive("train.encoder_lr_mult", self.encoder_lr_mult, allow_zero=True)
        check_positive("train.weight_decay", self.weight_decay, allow_zero=True)
        check_int("train.warmup_steps", self.warmup_steps, min_value=0)
        check_unit_interval("train.min_lr_ratio", self.min_lr_ratio)
        check_positive("train.grad_clip", self.grad_clip, allow_zero=True)
        check_one_of("train.device", self.device, ("auto", "cpu", "cuda"))
        check_int("train.num_threads", self.num_threads, min_value=0)
        check_int("train.checkpoint_every_steps", self.checkpoint_every_steps, min_value=0)


@dataclass(frozen=True)
class DepthLossConfig:
    """Weights of the training loss ``sig_weight * SigLoss + grad_weight * gradient matching``.

    Attributes:
        sig_weight: weight of :func:`sig_loss`.
        sig_lambda: its scale-invariance ``lambda`` (0.85, the authors').
        grad_weight: weight of :func:`gradient_matching_loss` (0 disables it).
        grad_scales: its number of scales.
        max_depth_m: ground truth above is ignored (and 0 = no value always is).
    """

    sig_weight: float = 1.0
    sig_lambda: float = 0.85
    grad_weight: float = 0.5
    grad_scales: int = 4
    max_depth_m: float = 3.0

    def __post_init__(self) -> None:
        check_positive("loss.sig_weight", self.sig_weight, allow_zero=True)
        check_positive("loss.grad_weight", self.grad_weight, allow_zero=True)
        if self.sig_weight + self.grad_weight == 0:
            fail("loss.sig_weight, loss.grad_weight", "not both 0", (self.sig_weight, self.grad_weight))
        check_unit_interval("loss.sig_lambda", self.sig_lambda)
        check_int("loss.grad_scales", self.grad_scales, min_value=1)
        check_positive("loss.max_depth_m", self.max_depth_m)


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
        fail("eval.band_m", "[min, max] with 0 < min < max", list(band))
    return TrainConfig(
        model=_section(ModelSpec, data.get("model"), "model"),
        data=_section(DataSpec, data.get("data"), "data"),
        train=_section(OptimSpec, data.get("train"), "train"),
        loss=_section(DepthLossConfig, data.get("loss"), "loss"),
        augment=_section(AugmentConfig, data.get("augment"), "augment"),
        eval_band_m=band,  # type: ignore[arg-type]
    )


def train_config_table(cfg: TrainConfig) -> dict[str, Any]:
    """The TOML table of ``cfg`` (sections ``model`` ... ``eval``): ``train_config_from_dict`` of it is ``cfg``."""
    table = {name: to_table(getattr(cfg, name)) for name in ("model", "data", "train", "loss", "augment")}
    table["eval"] = {"band_m": list(cfg.eval_band_m)}
    return table


def load_train_config(path: str | Path, overrides: Iterable[str] = ()) -> TrainConfig:
    """Read a TOML training config, then set each dotted ``KEY=VALUE`` of ``overrides`` (``--set``).

    Raises:
        InputError: missing or unparsable file. ConfigError: unknown keys, bad values or a malformed override.
    """
    data = read_toml(path, error=InputError)
    try:
        return train_config_from_dict(apply_overrides(data, overrides))
    except ConfigError as exc:
        raise ConfigError(f"{path}: {exc}") from None
