"""The depth training loop: AdamW, warm-up + cosine LR per step, seeded, resumable, metrics per epoch.

``OUT/`` holds ``config.json`` (the resolved recipe), ``last.pt`` (written every epoch and every
``checkpoint_every_steps``), ``best.pt`` (lowest validation AbsRel; lowest training loss without validation data), ``metrics.csv`` (one row per
epoch) and, for ``tiny``, ``model.onnx`` (export of best.pt). Running again with the same OUT resumes
from last.pt: the data order and augmentations of step s of epoch e come from ``(seed, e, s)``, so a
resumed run sees the same batches as an uninterrupted one.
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

from byogg.depth.learned_common import resolve_device
from byogg.errors import ConfigError, InputError
from byogg.eval.depth import DepthBand, aggregate_metrics, depth_metrics
from byogg.io.atomic import atomic_path
from byogg.training.config import TrainConfig
from byogg.training.data import DepthFolder, augment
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
    from tqdm import tqdm

    given = data if data else cfg.data.train
    folders = [str(given)] if isinstance(given, (str, Path)) else [str(f) for f in given]
    if not any(folders):
        raise ConfigError("training data: give --data DIR or data.train in the config")
    train_dir: str | tuple[str, ...] = folders[0] if len(folders) == 1 else tuple(folders)
    cfg = replace(cfg, data=replace(cfg.data, train=train_dir))
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    o = cfg.train
    if o.num_threads:
        torch.set_num_threads(o.num_threads)
    device = resolve_device(o.device, field="train.device")  # ConfigError when CUDA is asked for but absent
    progress = sys.stderr.isatty() if progress is None else progress
    band = DepthBand(*cfg.eval_band_m)

    torch.manual_seed(o.seed)
    model, desc = build_model(cfg.model)
    model.to(device)
    if o.channels_last:
        model.to(memory_format=torch.channels_last)
    doc = _config_doc(cfg, desc, train_dir)
    last = out / "last.pt"
    state = None
    if last.is_file():
        state = load_checkpoint(last)
        saved = state.get("config", {})
        for key in ("model", "data", "loss", "augment"):
            if saved.get(key) != doc.get(key):
                raise ConfigError(
                    f"{out}: resuming a run whose [{key}] differs from this config; use a new --out"
                )
    (out / "config.json").write_text(json.dumps(doc, indent=1) + "\n")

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
    opt = torch.optim.AdamW(groups, lr=o.lr, weight_decay=o.weight_decay)
    loss_fn = DepthLoss(cfg.loss)

    steps_per_epoch = len(train) // o.batch_size
    total = steps_per_epoch * o.epochs
    epoch, step_in_epoch, best = 0, 0, {"score": math.inf, "epoch": None}
    sums = {"loss": 0.0, "sig": 0.0, "grad": 0.0, "n": 0}
    if state is not None:
        model.load_state_dict(state["model"])
        opt.load_state_dict(state["optimizer"])
        epoch, step_in_epoch, best, sums = (
            state["epoch"],
            state["step_in_epoch"],
            state["best"],
            state["sums"],
        )
        log.info("resuming %s at epoch %d step %d", out, epoch, step_in_epoch)
    metrics_csv = out / "metrics.csv"
    rows = []
    if metrics_csv.is_file():
        with metrics_csv.open() as f:
            rows = [r for r in csv.DictReader(f) if int(r["epoch"]) <= epoch]

    def checkpoint(path: Path, ep: int, st: int) -> None:
        _save(
            path,
            {
                "model": model.state_dict(),
                "optimizer": opt.state_dict(),
                "epoch": ep,
                "step_in_epoch": st,
                "best": json.loads(json.dumps(best)),
                "sums": dict(sums),
                "config": doc,
                "torch": str(torch.__version__),
            },
        )

    t_epoch = time.perf_counter()
    last_metrics: dict[str, float] = {}
    while epoch < o.epochs:
        order = np.random.default_rng([o.seed, epoch]).permutation(len(train))
        model.train()
        if frozen:
            model.backbone.eval()
        bar = tqdm(
            total=steps_per_epoch,
            initial=step_in_epoch,
            desc=f"epoch {epoch + 1}/{o.epochs}",
            disable=not progress,
            unit="step",
            file=sys.stderr,
        )
        while step_in_epoch < steps_per_epoch:
            g = epoch * steps_per_epoch + step_in_epoch
            lr = lr_at(g, total, o)
            for grp in opt.param_groups:
                grp["lr"] = lr * grp["lr_mult"]
            rng = np.random.default_rng([o.seed, epoch, step_in_epoch])
            idx = order[step_in_epoch * o.batch_size : (step_in_epoch + 1) * o.batch_size]
            x, d, K = _batch(train, idx, cfg, rng, device)
            if o.channels_last:
                x = x.contiguous(memory_format=torch.channels_last)
            with torch.autocast(device.type, dtype=torch.bfloat16, enabled=o.precision == "bf16"):
                pred = model(x, K)
            loss, parts = loss_fn(pred.float(), d)
            opt.zero_grad(set_to_none=True)
            loss.backward()
            if o.grad_clip:
                torch.nn.utils.clip_grad_norm_(model.parameters(), o.grad_clip)
            opt.step()
            sums["loss"] += float(loss.detach())
            sums["sig"] += parts["sig"]
            sums["grad"] += parts.get("grad", 0.0)
            sums["n"] += 1
            step_in_epoch += 1
            bar.update(1)
            bar.set_postfix(loss=f"{sums['loss'] / sums['n']:.4f}", lr=f"{lr:.2e}", refresh=False)
            if not progress and step_in_epoch % 50 == 0:
                log.info(
                    "epoch %d step %d/%d loss %.4f lr %.2e",
                    epoch + 1,
                    step_in_epoch,
                    steps_per_epoch,
                    sums["loss"] / sums["n"],
                    lr,
                )
            if (
                o.checkpoint_every_steps
                and step_in_epoch % o.checkpoint_every_steps == 0
                and step_in_epoch < steps_per_epoch
            ):
                checkpoint(last, epoch, step_in_epoch)
        bar.close()
        n = max(1, sums["n"])
        row: dict[str, Any] = {
            "epoch": epoch + 1,
            "step": (epoch + 1) * steps_per_epoch,
            "lr": lr_at((epoch + 1) * steps_per_epoch - 1, total, o),
            "train_loss": sums["loss"] / n,
            "train_sig": sums["sig"] / n,
            "train_grad": sums["grad"] / n,
        }
        if val is not None:
            last_metrics = evaluate_folder(model, val, band, o.batch_size, device)
            for k in ("delta1", "delta2", "delta3", "abs_rel", "rmse", "log10"):
                row[f"val_{k}"] = last_metrics[k]
            score = last_metrics["abs_rel"]
        else:
            score = row["train_loss"]
        row["epoch_s"] = time.perf_counter() - t_epoch
        rows.append(row)
        epoch, step_in_epoch = epoch + 1, 0
        sums = {"loss": 0.0, "sig": 0.0, "grad": 0.0, "n": 0}
        if score < best["score"]:
            best = {
                "score": float(score),
                "by": "val_abs_rel" if val is not None else "train_loss",
                "epoch": epoch,
                "metrics": last_metrics,
            }
            checkpoint(out / "best.pt", epoch, 0)
        checkpoint(last, epoch, 0)
        with atomic_path(metrics_csv) as tmp, tmp.open("w", newline="") as f:
            wr = csv.DictWriter(f, fieldnames=CSV_FIELDS, extrasaction="ignore")
            wr.writeheader()
            wr.writerows(rows)
        msg = " ".join(
            f"{k}={float(v):.4f}" for k, v in row.items() if k not in ("epoch", "step") and v != ""
        )
        log.info("epoch %d/%d %s", epoch, o.epochs, msg)
        if progress or not sys.stderr.isatty():
            print(f"epoch {epoch}/{o.epochs}: {msg}", file=sys.stderr, flush=True)
        t_epoch = time.perf_counter()

    onnx_path = None
    if cfg.model.name == "tiny" and (out / "best.pt").is_file():
        from byogg.training.export import export_onnx

        best_state = load_checkpoint(out / "best.pt")
        model.load_state_dict(best_state["model"])
        model.to(memory_format=torch.contiguous_format)
        onnx_path = out / "model.onnx"
        export_onnx(model.cpu(), onnx_path, cfg.data.input_size_wh)
    return {
        "epochs_done": epoch,
        "best": best,
        "last_metrics": last_metrics,
        "onnx": str(onnx_path) if onnx_path else None,
    }
