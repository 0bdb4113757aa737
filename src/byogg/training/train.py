"""The depth training loop: AdamW, warm-up + cosine LR per step, seeded, resumable, metrics per epoch.

``OUT/`` holds ``config.toml`` (the resolved config: ``byogg train depth --config OUT/config.toml``
repeats the run), ``config.json`` (the same with the model's description, as the checkpoints record
it), ``last.pt`` (written every epoch and every ``checkpoint_every_steps``), ``best.pt`` (lowest
validation AbsRel; lowest training loss without validation data), ``metrics.csv`` (one row per
epoch) and, for ``tiny``, ``model.onnx`` (export of best.pt). Running again with the same OUT
resumes from last.pt: the data order and augmentations of step s of epoch e come from
``(seed, e, s)``, so a resumed run sees the same batches as an uninterrupted one.
"""

from __future__ import annotations

import csv
import json
import logging
import math
import sys
import time
from collections.abc import Sequence
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
import torch
from tqdm import tqdm

from byogg.depth.learned_common import resolve_device
from byogg.errors import ConfigError, InputError
from byogg.eval.depth import DepthBand, aggregate_metrics, depth_metrics
from byogg.io.atomic import atomic_path, write_text_atomic
from byogg.io.toml import write_toml
from byogg.training.config import TrainConfig, train_config_table
from byogg.training.data import DepthFolder, augment
from byogg.training.export import export_onnx
from byogg.training.losses import DepthLoss
from byogg.training.models import build_model, load_checkpoint

__all__ = ["train_depth", "evaluate_folder", "lr_at", "CSV_FIELDS"]

log = logging.getLogger(__name__)

CSV_FIELDS = (
    "epoch",
    "step",
    "lr",
    "train_loss",
    "train_sig",
    "train_grad",
    "val_delta1",
    "val_delta2",
    "val_delta3",
    "val_abs_rel",
    "val_rmse",
    "val_log10",
    "epoch_s",
)


def lr_at(step: int, total: int, cfg: Any) -> float:
    """Learning rate at ``step`` of ``total``: linear warm-up, then cosine from ``lr`` to ``lr * min_lr_ratio``."""
    if cfg.warmup_steps and step < cfg.warmup_steps:
        return cfg.lr * (step + 1) / cfg.warmup_steps
    t = min(1.0, (step - cfg.warmup_steps) / max(1, total - cfg.warmup_steps))
    return cfg.lr * (cfg.min_lr_ratio + (1 - cfg.min_lr_ratio) * 0.5 * (1 + math.cos(math.pi * t)))


def _batch(
    data: DepthFolder,
    idx: np.ndarray,
    cfg: TrainConfig,
    rng: np.random.Generator | None,
    device: torch.device,
) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    xs, ds, ks = [], [], []
    for i in idx:
        rgb, d, K = data.item(int(i))
        if rng is not None:
            x, d, K = augment(rgb, d, K, cfg.augment, rng)
        else:
            x = rgb.astype(np.float32) / 255.0
        xs.append(x.transpose(2, 0, 1))
        ds.append(d[None])
        ks.append(K)
    t = lambda a: torch.from_numpy(np.ascontiguousarray(np.stack(a))).to(device)  # noqa: E731
    return t(xs), t(ds), t(ks)


@torch.no_grad()
def evaluate_folder(
    model: torch.nn.Module,
    data: DepthFolder,
    band: DepthBand,
    batch_size: int = 8,
    device: torch.device | None = None,
) -> dict[str, float]:
    """Aggregate depth metrics of ``model`` on every image of ``data`` (at the data's size)."""
    device = device or torch.device("cpu")
    model.eval()
    rows = []
    for s in range(0, len(data), batch_size):
        x, d, K = _batch(data, np.arange(s, min(len(data), s + batch_size)), None, None, device)  # type: ignore[arg-type]
        pred = model(x, K).float().cpu().numpy()[:, 0]
        gt = d.cpu().numpy()[:, 0]
        rows.extend(depth_metrics(p, g, band) for p, g in zip(pred, gt, strict=True))
    return aggregate_metrics(rows)


def _save(path: Path, obj: dict[str, Any]) -> None:
    with atomic_path(path) as tmp:
        torch.save(obj, tmp)


_CONFIG_HEADER = """The resolved config of this training run (byogg train depth).
Repeat the run with: byogg train depth --config config.toml --out RUN"""


def _config_doc(cfg: TrainConfig, desc: dict[str, Any], train_dir: str | tuple[str, ...]) -> dict[str, Any]:
    d = cfg.to_dict()
    d["data"]["train"] = train_dir if isinstance(train_dir, str) else list(train_dir)
    d["model_description"] = desc
    return json.loads(json.dumps(d, default=list))


def train_depth(
    cfg: TrainConfig,
    out: str | Path,
    *,
    data: str | Path | Sequence[str | Path] | None = None,
    progress: bool | None = None,
) -> dict[str, Any]:
    """Train (or resume training) the network of ``cfg`` into ``out``.

    Args:
        cfg: the recipe.
        out: run folder (created; an existing last.pt there is resumed).
        data: training folder, or folders (overrides ``cfg.data.train``).
        progress: tqdm bar (default: when stderr is a terminal).

    Returns:
        ``{"epochs_done", "best", "last_metrics", "onnx"}``.

    Raises:
        ConfigError: a resumed run whose model or data differ from the saved recipe.
    """
    cfg, folders = _with_data(cfg, data)
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    o = cfg.train
    if o.num_threads:
        torch.set_num_threads(o.num_threads)
    device = resolve_device(o.device, field="train.device")  # ConfigError when CUDA is asked for but absent
    progress = sys.stderr.isatty() if progress is None else progress

    torch.manual_seed(o.seed)
    model, desc = build_model(cfg.model)
    model.to(device)
    if o.channels_last:
        model.to(memory_format=torch.channels_last)
    doc = _config_doc(cfg, desc, cfg.data.train)
    saved = _saved_state(out, doc)
    write_text_atomic(out / "config.json", json.dumps(doc, indent=1) + "\n")
    write_toml(out / "config.toml", train_config_table(cfg), header=_CONFIG_HEADER)

    train = DepthFolder(
        folders, cfg.data.input_size_wh, limit=cfg.data.limit_train or None, progress=progress
    )
    val = (
        DepthFolder(cfg.data.val, cfg.data.input_size_wh, limit=cfg.data.limit_val or None, progress=progress)
        if cfg.data.val
        else None
    )
    if len(train) < o.batch_size:
        raise InputError(f"{'+'.join(folders)}: {len(train)} images, fewer than one batch ({o.batch_size})")
    opt = _optimizer(model, cfg)
    run = _Run(model, opt, DepthLoss(cfg.loss), train, val, cfg, device, doc, out, progress)
    if saved is not None:
        run.resume(saved)
    last_metrics: dict[str, float] = {}
    while run.epoch < o.epochs:
        run.train_epoch()
        last_metrics = run.end_epoch()

    onnx_path = None
    if cfg.model.name == "tiny" and (out / "best.pt").is_file():
        best_state = load_checkpoint(out / "best.pt")
        model.load_state_dict(best_state["model"])
        model.to(memory_format=torch.contiguous_format)
        onnx_path = out / "model.onnx"
        export_onnx(model.cpu(), onnx_path, cfg.data.input_size_wh)
    return {
        "epochs_done": run.epoch,
        "best": run.best,
        "last_metrics": last_metrics,
        "onnx": str(onnx_path) if onnx_path else None,
    }


def _with_data(
    cfg: TrainConfig, data: str | Path | Sequence[str | Path] | None
) -> tuple[TrainConfig, list[str]]:
    """``cfg`` with ``data.train`` set to the training folders (``data``, else the config's), and those folders.

    Raises:
        ConfigError: no training folder at all.
    """
    given = data if data else cfg.data.train
    folders = [str(given)] if isinstance(given, (str, Path)) else [str(f) for f in given]
    if not any(folders):
        raise ConfigError("training data: give --data DIR or data.train in the config")
    train_dir: str | tuple[str, ...] = folders[0] if len(folders) == 1 else tuple(folders)
    return replace(cfg, data=replace(cfg.data, train=train_dir)), folders


def _saved_state(out: Path, doc: dict[str, Any]) -> dict[str, Any] | None:
    """The state in ``out/last.pt`` to resume from (None: a new run).

    Raises:
        ConfigError: the saved run's model, data, loss or augmentations differ from ``doc``.
    """
    last = out / "last.pt"
    if not last.is_file():
        return None
    state = load_checkpoint(last)
    saved = state.get("config", {})
    for key in ("model", "data", "loss", "augment"):
        if saved.get(key) != doc.get(key):
            raise ConfigError(f"{out}: resuming a run whose [{key}] differs from this config; use a new --out")
    return state


def _optimizer(model: torch.nn.Module, cfg: TrainConfig) -> torch.optim.Optimizer:
    """AdamW over the decoder (learning-rate factor 1) and, unless frozen, the encoder (``encoder_lr_mult``)."""
    o = cfg.train
    frozen = cfg.model.encoder == "frozen"
    if frozen:
        for p in model.backbone.parameters():
            p.requires_grad_(False)
    enc_ids = {id(p) for p in model.backbone.parameters()}
    groups = [
        {
            "params": [p for p in model.parameters() if p.requires_grad and id(p) not in enc_ids],
            "lr_mult": 1.0,
        }
    ]
    if not frozen:
        groups.append({"params": [p for p in model.backbone.parameters()], "lr_mult": o.encoder_lr_mult})
    return torch.optim.AdamW(groups, lr=o.lr, weight_decay=o.weight_decay)


def _zero_sums() -> dict[str, Any]:
    return {"loss": 0.0, "sig": 0.0, "grad": 0.0, "n": 0}


class _Run:
    """One training run in progress: where it is (epoch, step, best epoch, the epoch's loss sums),
    one epoch of steps, the end-of-epoch validation and checkpoints."""

    def __init__(
        self,
        model: torch.nn.Module,
        opt: torch.optim.Optimizer,
        loss_fn: DepthLoss,
        train: DepthFolder,
        val: DepthFolder | None,
        cfg: TrainConfig,
        device: torch.device,
        doc: dict[str, Any],
        out: Path,
        progress: bool,
    ) -> None:
        self.model, self.opt, self.loss_fn = model, opt, loss_fn
        self.train, self.val, self.cfg, self.device = train, val, cfg, device
        self.doc, self.out, self.progress = doc, out, progress
        self.band = DepthBand(*cfg.eval_band_m)
        self.steps_per_epoch = len(train) // cfg.train.batch_size
        self.total = self.steps_per_epoch * cfg.train.epochs
        self.epoch, self.step_in_epoch = 0, 0
        self.best: dict[str, Any] = {"score": math.inf, "epoch": None}
        self.sums = _zero_sums()
        self.rows: list[dict[str, Any]] = []
        self.t_epoch = time.perf_counter()

    def resume(self, state: dict[str, Any]) -> None:
        """Continue from a saved state (last.pt) and the metrics rows of the epochs it finished."""
        self.model.load_state_dict(state["model"])
        self.opt.load_state_dict(state["optimizer"])
        self.epoch, self.step_in_epoch = state["epoch"], state["step_in_epoch"]
        self.best, self.sums = state["best"], state["sums"]
        log.info("resuming %s at epoch %d step %d", self.out, self.epoch, self.step_in_epoch)
        metrics_csv = self.out / "metrics.csv"
        if metrics_csv.is_file():
            with metrics_csv.open() as f:
                self.rows = [r for r in csv.DictReader(f) if int(r["epoch"]) <= self.epoch]

    def checkpoint(self, path: Path, ep: int, st: int) -> None:
        _save(
            path,
            {
                "model": self.model.state_dict(),
                "optimizer": self.opt.state_dict(),
                "epoch": ep,
                "step_in_epoch": st,
                "best": json.loads(json.dumps(self.best)),
                "sums": dict(self.sums),
                "config": self.doc,
                "torch": str(torch.__version__),
            },
        )

    def train_epoch(self) -> None:
        """The remaining steps of the current epoch (data order from ``(seed, epoch)``, augmentations from
        ``(seed, epoch, step)``); last.pt every ``checkpoint_every_steps``."""
        o, model, sums = self.cfg.train, self.model, self.sums
        order = np.random.default_rng([o.seed, self.epoch]).permutation(len(self.train))
        model.train()
        if self.cfg.model.encoder == "frozen":
            model.backbone.eval()
        bar = tqdm(
            total=self.steps_per_epoch,
            initial=self.step_in_epoch,
            desc=f"epoch {self.epoch + 1}/{o.epochs}",
            disable=not self.progress,
            unit="step",
            file=sys.stderr,
        )
        while self.step_in_epoch < self.steps_per_epoch:
            step = self.step_in_epoch
            lr = lr_at(self.epoch * self.steps_per_epoch + step, self.total, o)
            for grp in self.opt.param_groups:
                grp["lr"] = lr * grp["lr_mult"]
            rng = np.random.default_rng([o.seed, self.epoch, step])
            idx = order[step * o.batch_size : (step + 1) * o.batch_size]
            x, d, K = _batch(self.train, idx, self.cfg, rng, self.device)
            if o.channels_last:
                x = x.contiguous(memory_format=torch.channels_last)
            with torch.autocast(self.device.type, dtype=torch.bfloat16, enabled=o.precision == "bf16"):
                pred = model(x, K)
            loss, parts = self.loss_fn(pred.float(), d)
            self.opt.zero_grad(set_to_none=True)
            loss.backward()
            if o.grad_clip:
                torch.nn.utils.clip_grad_norm_(model.parameters(), o.grad_clip)
            self.opt.step()
            sums["loss"] += float(loss.detach())
            sums["sig"] += parts["sig"]
            sums["grad"] += parts.get("grad", 0.0)
            sums["n"] += 1
            self.step_in_epoch += 1
            bar.update(1)
            bar.set_postfix(loss=f"{sums['loss'] / sums['n']:.4f}", lr=f"{lr:.2e}", refresh=False)
            if not self.progress and self.step_in_epoch % 50 == 0:
                log.info(
                    "epoch %d step %d/%d loss %.4f lr %.2e",
                    self.epoch + 1,
                    self.step_in_epoch,
                    self.steps_per_epoch,
                    sums["loss"] / sums["n"],
                    lr,
                )
            if (
                o.checkpoint_every_steps
                and self.step_in_epoch % o.checkpoint_every_steps == 0
                and self.step_in_epoch < self.steps_per_epoch
            ):
                self.checkpoint(self.out / "last.pt", self.epoch, self.step_in_epoch)
        bar.close()

    def end_epoch(self) -> dict[str, float]:
        """Validate, record the epoch's row, write best.pt (a better score), last.pt and metrics.csv; returns
        the validation metrics (empty without validation data)."""
        o, spe = self.cfg.train, self.steps_per_epoch
        n = max(1, self.sums["n"])
        row: dict[str, Any] = {
            "epoch": self.epoch + 1,
            "step": (self.epoch + 1) * spe,
            "lr": lr_at((self.epoch + 1) * spe - 1, self.total, o),
            "train_loss": self.sums["loss"] / n,
            "train_sig": self.sums["sig"] / n,
            "train_grad": self.sums["grad"] / n,
        }
        metrics: dict[str, float] = {}
        if self.val is not None:
            metrics = evaluate_folder(self.model, self.val, self.band, o.batch_size, self.device)
            for k in ("delta1", "delta2", "delta3", "abs_rel", "rmse", "log10"):
                row[f"val_{k}"] = metrics[k]
            score = metrics["abs_rel"]
        else:
            score = row["train_loss"]
        row["epoch_s"] = time.perf_counter() - self.t_epoch
        self.rows.append(row)
        self.epoch, self.step_in_epoch = self.epoch + 1, 0
        self.sums = _zero_sums()
        if score < self.best["score"]:
            self.best = {
                "score": float(score),
                "by": "val_abs_rel" if self.val is not None else "train_loss",
                "epoch": self.epoch,
                "metrics": metrics,
            }
            self.checkpoint(self.out / "best.pt", self.epoch, 0)
        self.checkpoint(self.out / "last.pt", self.epoch, 0)
        with atomic_path(self.out / "metrics.csv") as tmp, tmp.open("w", newline="") as f:
            wr = csv.DictWriter(f, fieldnames=CSV_FIELDS, extrasaction="ignore")
            wr.writeheader()
            wr.writerows(self.rows)
        msg = " ".join(
            f"{k}={float(v):.4f}" for k, v in row.items() if k not in ("epoch", "step") and v != ""
        )
        log.info("epoch %d/%d %s", self.epoch, o.epochs, msg)
        if self.progress or not sys.stderr.isatty():
            print(f"epoch {self.epoch}/{o.epochs}: {msg}", file=sys.stderr, flush=True)
        self.t_epoch = time.perf_counter()
        return metrics
