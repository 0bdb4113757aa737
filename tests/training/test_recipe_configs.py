"""Every training config of the shipped recipe loads, and the recipe chains the stages in order: the earlier stages
in configs/history/, the last (shipped) one in configs/."""

from __future__ import annotations

import re
from pathlib import Path

from byogg.training.config import load_train_config

ROOT = Path(__file__).resolve().parents[2]


def test_recipe_configs_load_and_chain():
    script = (ROOT / "scripts" / "tiny_depth_recipe.sh").read_text()
    stages = re.findall(r"--config (configs/\S+\.toml) --out (runs/\S+)", script)
    assert [c for c, _ in stages] == [
        "configs/history/tiny_depth.toml",
        "configs/history/tiny_depth_finetune.toml",
        "configs/history/tiny_depth_stage3.toml",
        "configs/history/tiny_depth_stage4.toml",
        "configs/history/tiny_depth_stage5.toml",
        "configs/history/tiny_depth_stage8.toml",
        "configs/history/tiny_depth_stage9.toml",
        "configs/history/tiny_depth_stage10.toml",
        "configs/history/tiny_depth_stage11.toml",
        "configs/tiny_depth_stage12.toml",
    ]
    # configs/ holds the shipped (last) training stage only (next to run configs), configs/history/ every stage before it
    assert [p.relative_to(ROOT).as_posix() for p in (ROOT / "configs").glob("tiny_depth*.toml")] == [stages[-1][0]]
    assert sorted(p.relative_to(ROOT).as_posix() for p in (ROOT / "configs" / "history").glob("*.toml")) == sorted(
        c for c, _ in stages[:-1]
    )
    for k, (cfg_path, _) in enumerate(stages):
        cfg = load_train_config(ROOT / cfg_path)
        assert cfg.model.name == "tiny"
        if k:  # each later stage starts from the previous stage's best checkpoint, or from its export imported back
            prev_run = stages[k - 1][1]
            prev = f"{prev_run}/best.pt"
            imported = re.search(
                rf"export {re.escape(prev)} --out (\S+\.onnx).*?import-onnx (\S+\.onnx) .*?--out (\S+)",
                script,
                re.S,
            )
            if imported and imported.group(1) == imported.group(2):
                prev = imported.group(3)
            assert cfg.model.encoder_checkpoint == prev and cfg.model.decoder_checkpoint == prev
    assert f"{stages[-1][1]}/best.pt --out src/byogg/depth/weights/tiny_depth.onnx" in script


def test_experiment_configs_load():
    """configs/experiments/: stages trained and measured but not shipped (docs/results/depth.md). Each names its command in
    its header, and starts from a run of the shipped recipe, of another experiment, or from the shipped ONNX weights
    imported back by an ``import-onnx`` command in an experiment's header."""
    script = (ROOT / "scripts" / "tiny_depth_recipe.sh").read_text()
    runs = {
        f"{out}/best.pt" for _, out in re.findall(r"--config (configs/\S+\.toml) --out (runs/\S+)", script)
    }
    paths = sorted((ROOT / "configs" / "experiments").glob("*.toml"))
    assert paths
    own_run = {}  # each experiment's output checkpoint, from the command in its header
    for p in paths:
        rel = p.relative_to(ROOT).as_posix()
        m = re.search(rf"--config {re.escape(rel)} --out (runs/\S+)", p.read_text())
        assert m, f"{rel}: no command with --config {rel} --out RUN in its header"
        own_run[p] = f"{m.group(1)}/best.pt"
    imported = {  # the shipped ONNX weights imported back, by a command in an experiment's header
        out for q in paths
        for out in re.findall(r"import-onnx src/byogg/depth/weights/tiny_depth\.onnx .*?--out (runs/\S+)", q.read_text())
    }
    for p in paths:
        cfg = load_train_config(p)
        init = cfg.model.encoder_checkpoint
        assert cfg.model.name == "tiny" and cfg.model.decoder_checkpoint == init
        assert init in runs | set(own_run.values()) | imported and init != own_run[p], (p.name, init)
