"""``byogg train ...``: train the learned depth models (needs the ``torch`` extra).

The ``byogg.training`` modules other than ``config`` and ``data`` import torch at their top: each
command imports them inside, once ``require_package`` has found torch, so a missing extra is one line
and ``byogg --help`` stays fast.
"""

from __future__ import annotations

import hashlib
import json
import math
from dataclasses import replace
from pathlib import Path
from typing import Any

import click

from byogg.errors import ConfigError, InputError, require_package
from byogg.io.atomic import atomic_path
from byogg.io.outputs import check_out_dir, write_json
from byogg.io.toml import write_toml
from byogg.training.config import load_train_config, train_config_from_dict
from byogg.training.data import DepthFolder, list_pairs

_IMPORT_HEADER = """The settings of this checkpoint (byogg train import-onnx); [model] is the network read from
the ONNX file's recipe. Repeat it with:
  byogg train import-onnx ONNX --data DATA [--data DATA ...] --images N --out CHECKPOINT"""


@click.group("train")
def train_group() -> None:
    """Train learned components (torch extra)."""


@train_group.command("depth")
@click.option(
    "--data",
    "data",
    multiple=True,
    type=click.Path(path_type=Path),
    help="Training folder (byogg synth depth-dataset layout: rgb/, depth/, intrinsics.txt); repeat it to "
    "train on several folders (of one camera or several), read in the order given (default: data.train).",
)
@click.option(
    "--config", "config_path", required=True, type=click.Path(path_type=Path), help="Training recipe (TOML)."
)
@click.option(
    "--out",
    required=True,
    type=click.Path(path_type=Path),
    help="Run folder: config.toml, last.pt, best.pt, metrics.csv, config.json, model.onnx; an existing run is "
    "resumed.",
)
@click.option(
    "--val",
    "val",
    default=None,
    type=click.Path(path_type=Path),
    help="Validation folder (overrides data.val).",
)
@click.option("--epochs", default=None, type=click.IntRange(min=1), help="Override train.epochs.")
@click.option(
    "--device", default=None, type=click.Choice(["auto", "cpu", "cuda"]), help="Override train.device."
)
@click.option(
    "--set",
    "overrides",
    multiple=True,
    metavar="KEY=VALUE",
    help="Set a key of the config (dotted, a TOML value: train.lr=5e-4, model.params.decoder_rays=true); "
    "repeatable; --data, --val, --epochs and --device win over it.",
)
@click.option("--no-progress", is_flag=True, help="Hide the progress bar.")
def train_depth_cmd(
    data: tuple[Path, ...],
    config_path: Path,
    out: Path,
    val: Path | None,
    epochs: int | None,
    device: str | None,
    overrides: tuple[str, ...],
    no_progress: bool,
) -> None:
    """Train a monocular metric depth network (SigLoss + gradient matching; resumable).

    OUT/config.toml records the resolved config: `byogg train depth --config OUT/config.toml --out RUN`
    repeats the run.
    """
    check_out_dir(out)
    require_package("torch", "torch")
    from byogg.training.train import train_depth  # torch (see the module docstring)

    cfg = load_train_config(config_path, overrides)
    if val is not None:
        cfg = replace(cfg, data=replace(cfg.data, val=str(val)))
    if cfg.data.val:
        list_pairs(cfg.data.val)
    for folder in data or [f for f in _folders(cfg.data.train) if f]:
        list_pairs(folder)
    if epochs is not None or device is not None:
        cfg = replace(
            cfg,
            train=replace(cfg.train, epochs=epochs or cfg.train.epochs, device=device or cfg.train.device),
        )
    res = train_depth(cfg, out, data=list(data), progress=False if no_progress else None)
    b = res["best"]
    click.echo(
        f"trained {res['epochs_done']} epochs; best epoch {b.get('epoch')} ({b.get('by')} {b.get('score', float('nan')):.4f})"
    )
    if res["onnx"]:
        click.echo(f"onnx: {res['onnx']}")
    click.echo(f"run: {out}/ (config.toml, last.pt, best.pt, metrics.csv, config.json)")


def _check_out_file(out: Path) -> None:
    """Check, before any work, that the file ``out`` can be written (its folder exists or can be made).

    Raises:
        InputError: ``out`` is a folder, or its folder cannot be made.
    """
    if out.is_dir():
        raise InputError(f"--out {out}: expected a file, got a folder")
    check_out_dir(out.parent, what=f"--out {out}: its folder")


def _folders(train: str | list[str] | tuple[str, ...]) -> list[str]:
    """The training folders a run's config records (one string, or a list)."""
    return [train] if isinstance(train, str) else list(train)


def _data_command(folder: str, role: str) -> dict:
    """How a depth-dataset folder was made, from its meta.json (None fields when it has none)."""
    meta_path = Path(folder) / "meta.json"
    meta = json.loads(meta_path.read_text()) if folder and meta_path.is_file() else {}
    out = {
        "role": role,
        "folder": folder,
        **{k: meta.get(k) for k in ("generator", "seed", "n_images", "split")},
    }
    if meta.get("generator") == "byogg.sim.depth_dataset":
        gen = meta.get("config") if isinstance(meta.get("config"), dict) else {}
        camera = str(gen.get("camera", "hannes"))
        cam_arg = ""
        # a named camera, or a file: the folder's own intrinsics.txt is that camera
        if camera.lower() != "hannes":
            intrinsics = Path(folder) / "intrinsics.txt"
            named = camera.lower() == "d435"
            cam_arg = f" --camera {camera if named else intrinsics}"
            if not named and intrinsics.is_file():
                out["intrinsics"] = intrinsics.read_text().strip()
        if gen.get("width_px"):
            cam_arg += f" --size {gen['width_px']} {gen['height_px']}"
        out["command"] = (
            f"byogg synth depth-dataset --n {meta['n_images']} --seed {meta['seed']} "
            f"--split-objects {meta['split']} --views {meta.get('views', 'synv2')}{cam_arg} --out {folder}"
        )
    return out


@train_group.command("export")
@click.argument("checkpoint", type=click.Path(path_type=Path))
@click.option(
    "--out", required=True, type=click.Path(path_type=Path), help="ONNX file to write (and its recipe .json)."
)
@click.option(
    "--size",
    nargs=2,
    type=int,
    default=None,
    help="Export input width height (default: the run's input size).",
)
@click.option(
    "--test-metrics",
    "test_metrics",
    default=None,
    type=click.Path(path_type=Path),
    help="metrics.json of `byogg eval depth` to record in the recipe.",
)
def train_export_cmd(
    checkpoint: Path, out: Path, size: tuple[int, int] | None, test_metrics: Path | None
) -> None:
    """Export a `tiny` checkpoint (best.pt / last.pt) to ONNX, check it against torch, write OUT.json (the recipe)."""
    _check_out_file(out)
    require_package("torch", "torch")
    require_package("onnx", "torch")
    from byogg.training.export import export_onnx  # torch (see the module docstring)
    from byogg.training.models import build_model, load_checkpoint

    if not checkpoint.is_file():
        raise InputError(f"{checkpoint}: checkpoint file not found")
    if test_metrics is not None and not test_metrics.is_file():
        raise InputError(f"{test_metrics}: metrics file not found")
    try:
        state = load_checkpoint(checkpoint)
    except Exception as exc:  # torch raises several types for a bad file
        raise InputError(f"{checkpoint}: not a readable torch checkpoint ({type(exc).__name__})") from None
    if not isinstance(state, dict) or "config" not in state or "model" not in state:
        raise InputError(f"{checkpoint}: not a byogg training checkpoint (expected 'model' and 'config')")
    saved = state["config"]
    doc = {k: v for k, v in saved.items() if k in ("model", "data", "train", "loss", "augment")}
    doc["model"] = {**doc["model"], "encoder_checkpoint": "", "decoder": "random", "decoder_checkpoint": ""}
    cfg = train_config_from_dict(doc)
    if cfg.model.name != "tiny":
        raise ConfigError(
            f"{checkpoint}: only 'tiny' checkpoints export to the embedded ONNX format, got {cfg.model.name!r}"
        )
    model, _ = build_model(cfg.model)
    model.load_state_dict(state["model"])
    wh = tuple(size) if size else cfg.data.input_size_wh
    diff = export_onnx(model, out, wh, metadata={"model": "tiny", "source_checkpoint": checkpoint.name})
    n_params = sum(p.numel() for p in model.parameters())
    recipe = {
        "model": "tiny",
        "onnx": out.name,
        "onnx_bytes": out.stat().st_size,
        "params": n_params,
        "input_size_wh": list(wh),
        "onnx_vs_torch_max_abs_m": diff,
        "checkpoint": {"file": str(checkpoint), "epoch": state.get("epoch"), "best": state.get("best")},
        "config": saved,
        "seeds": {"train": saved.get("train", {}).get("seed")},
        "data": [
            *(_data_command(f, "train") for f in _folders(saved["data"].get("train", ""))),
            _data_command(saved["data"].get("val", ""), "val"),
        ],
        "train_command": "byogg train depth --data DATA/train --val DATA/val --config CONFIG --out RUN "
        "(CONFIG = 'config' below; the shipped weights: configs/history/*.toml then configs/tiny_depth_stage12.toml, as scripts/tiny_depth_recipe.sh runs them, see docs/depth.md)",
        "torch": state.get("torch"),
    }
    _record_init_chain(recipe, saved, load_checkpoint)
    if test_metrics is not None:
        ev = json.loads(test_metrics.read_text())
        recipe["test"] = ev
        recipe["data"].append(_data_command(ev.get("data", ""), "test"))
    write_json(out.with_suffix(".json"), recipe)
    click.echo(
        f"onnx: {out} ({out.stat().st_size / 1e6:.2f} MB, {n_params / 1e6:.2f} M params, "
        f"max |onnx - torch| = {diff:.2e} m); recipe: {out.with_suffix('.json')}"
    )


def _record_init_chain(recipe: dict[str, Any], saved: dict[str, Any], load_checkpoint: Any) -> None:
    """Record in ``recipe`` the stage a multi-stage run started from, that stage's own start, and so on.

    ``recipe["init_from"]`` (nested) holds each earlier checkpoint's file, epoch, best and config (at
    most 8 levels; an imported ONNX file's own recipe ends the chain), ``recipe["seeds"]`` their seeds.
    ``load_checkpoint`` is :func:`byogg.training.models.load_checkpoint` (a torch module, imported by
    the caller).
    """
    parent, seeds, level = recipe, recipe["seeds"], 0
    init = saved["model"].get("encoder_checkpoint") or saved["model"].get("decoder_checkpoint")
    while init and Path(init).is_file() and level < 8:
        prev = load_checkpoint(init)
        if not (isinstance(prev, dict) and "config" in prev):
            break
        parent["init_from"] = {
            "file": init,
            "epoch": prev.get("epoch"),
            "best": prev.get("best"),
            "config": prev["config"],
        }
        level += 1
        seeds["init_train" if level == 1 else f"init_train_{level}"] = (
            prev["config"].get("train", {}).get("seed")
        )
        parent = parent["init_from"]
        # `byogg train import-onnx`: the exported file's own recipe goes on the chain
        if "imported_from" in prev:
            parent["imported_from"] = prev["imported_from"]
            old = prev.get("recipe") or {}
            if old.get("init_from"):
                parent["init_from"] = old["init_from"]
            for key, seed in (old.get("seeds") or {}).items():
                if key.startswith("init_train"):
                    k = 1 if key == "init_train" else int(key.rsplit("_", 1)[1])
                    seeds[f"init_train_{level + k}"] = seed
            break
        pm = prev["config"].get("model", {})
        init = pm.get("encoder_checkpoint") or pm.get("decoder_checkpoint")


@train_group.command("import-onnx")
@click.argument("onnx_file", type=click.Path(path_type=Path))
@click.option(
    "--data",
    "data",
    required=True,
    multiple=True,
    type=click.Path(path_type=Path),
    help="Calibration folder(s) (depth-dataset layout): the BatchNorm statistics are measured on their images.",
)
@click.option(
    "--images", default=256, show_default=True, type=click.IntRange(min=16), help="Calibration images."
)
@click.option(
    "--out",
    required=True,
    type=click.Path(path_type=Path),
    help="Checkpoint to write (.pt); its settings go beside it (OUT with the suffix .toml).",
)
def train_import_onnx_cmd(onnx_file: Path, data: tuple[Path, ...], images: int, out: Path) -> None:
    """A training checkpoint from an exported `tiny` ONNX file (e.g. the shipped weights), to fine-tune it.

    The export folded BatchNorm into the convolutions; it is unfolded with statistics measured on the
    calibration images (byogg.training.onnx_import). Use OUT as model.encoder_checkpoint and
    decoder_checkpoint (decoder = "checkpoint") of a training config. OUT.toml (beside it) records the
    settings and the network.
    """
    _check_out_file(out)
    require_package("torch", "torch")
    require_package("onnx", "torch")
    import torch  # the torch extra (see the module docstring)

    from byogg.training.export import compare_onnx
    from byogg.training.onnx_import import net_config_of_recipe, recipe_of, tiny_from_onnx

    if not onnx_file.is_file():
        raise InputError(f"{onnx_file}: ONNX weights file not found")
    recipe = recipe_of(onnx_file)
    cfg = net_config_of_recipe(recipe, onnx_file.with_suffix(".json"))
    size = recipe.get("input_size_wh") or (recipe["config"].get("data") or {}).get("input_size_wh")
    if not size:
        raise InputError(f"{onnx_file.with_suffix('.json')}: no input_size_wh (the network's training size)")
    per = math.ceil(images / len(data))
    xs, ks = [], []
    for folder in data:
        d = DepthFolder(folder, tuple(size), limit=per)  # the first images of each folder
        xs.append(torch.from_numpy(d.rgb_u8).permute(0, 3, 1, 2).float() / 255.0)
        cams = [d.cameras[c] for c in d.camera_index]
        ks.append(torch.tensor([[c.fx, c.fy, c.cx, c.cy] for c in cams], dtype=torch.float32))
    x, K = torch.cat(xs)[:images], torch.cat(ks)[:images]
    net = tiny_from_onnx(onnx_file, x, K, cfg)
    diff = compare_onnx(net, onnx_file, x[:4], K[:4])
    saved = dict(recipe["config"])
    best = (recipe.get("checkpoint") or {}).get("best")
    obj = {
        "model": net.state_dict(),
        "config": saved,
        "epoch": (recipe.get("checkpoint") or {}).get("epoch"),
        "best": best,
        "imported_from": {
            "onnx": str(onnx_file),
            "onnx_sha256": hashlib.sha256(onnx_file.read_bytes()).hexdigest(),
            "calibration": [str(f) for f in data],
            "calibration_images": int(x.shape[0]),
            "max_abs_vs_onnx_m": diff,
        },
        "recipe": recipe,
        "torch": str(torch.__version__),
    }
    out.parent.mkdir(parents=True, exist_ok=True)
    with atomic_path(out) as tmp:
        torch.save(obj, tmp)
    settings = {
        "import_onnx": {
            "onnx": str(onnx_file),
            "onnx_sha256": obj["imported_from"]["onnx_sha256"],
            "data": [str(f) for f in data],
            "images": images,
            "out": str(out),
        },
        "model": {"name": "tiny", "params": cfg.to_dict()},
    }
    write_toml(out.with_suffix(".toml"), settings, header=_IMPORT_HEADER)
    click.echo(
        f"checkpoint: {out} (from {onnx_file}, BatchNorm measured on {x.shape[0]} images, "
        f"max |torch - onnx| = {diff:.2e} m); settings: {out.with_suffix('.toml')}"
    )
