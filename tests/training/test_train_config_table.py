"""train_config_table is the inverse of train_config_from_dict (the run folder's config.toml); the rules."""

from pathlib import Path

import pytest

pytest.importorskip("torch")

from byogg.errors import ConfigError  # noqa: E402
from byogg.io.toml import read_toml, write_toml  # noqa: E402
from byogg.training.config import (  # noqa: E402
    TrainConfig,
    load_train_config,
    train_config_from_dict,
    train_config_table,
)

ROOT = Path(__file__).resolve().parents[2]
RECIPES = sorted((ROOT / "configs").glob("tiny_depth*.toml")) + sorted((ROOT / "configs" / "history").glob("*.toml"))


@pytest.mark.parametrize("path", RECIPES, ids=lambda p: p.name)
def test_table_round_trip_of_every_recipe(path, tmp_path):
    cfg = load_train_config(path)
    assert train_config_from_dict(train_config_table(cfg)) == cfg
    write_toml(tmp_path / "config.toml", train_config_table(cfg))
    assert load_train_config(tmp_path / "config.toml") == cfg


def test_round_trip_of_folder_lists_and_defaults(tmp_path):
    cfg = train_config_from_dict({"data": {"train": ["a", "b"], "val": "v"}, "eval": {"band_m": [0.3, 1.5]}})
    write_toml(tmp_path / "c.toml", train_config_table(cfg))
    back = load_train_config(tmp_path / "c.toml")
    assert back == cfg and back.data.train == ("a", "b") and back.eval_band_m == (0.3, 1.5)
    assert train_config_from_dict(train_config_table(TrainConfig())) == TrainConfig()


def test_overrides(tmp_path):
    path = tmp_path / "c.toml"
    path.write_text('[train]\nepochs = 3\n[model.params]\ndecoder_rays = false\n')
    cfg = load_train_config(path, ["train.epochs=5", "model.params.decoder_rays=true", "data.val=somewhere"])
    assert cfg.train.epochs == 5 and cfg.model.params == {"decoder_rays": True} and cfg.data.val == "somewhere"
    assert read_toml(path)["train"]["epochs"] == 3  # the file is not touched
    with pytest.raises(ConfigError, match=r"c\.toml: \[train\]: unknown key"):
        load_train_config(path, ["train.epoch=5"])


@pytest.mark.parametrize(
    "doc, what",
    [
        ({"model": {"name": "big"}}, "model.name"),
        ({"model": {"decoder": "checkpoint"}}, "model.decoder_checkpoint"),
        ({"data": {"input_size_wh": [16, 16]}}, "data.input_size_wh"),
        ({"data": {"limit_val": -1}}, "data.limit_val"),
        ({"train": {"epochs": 0}}, "train.epochs"),
        ({"train": {"lr": 0.0}}, "train.lr"),
        ({"train": {"min_lr_ratio": 1.5}}, "train.min_lr_ratio"),
        ({"train": {"grad_clip": -1.0}}, "train.grad_clip"),
        ({"train": {"device": "tpu"}}, "train.device"),
        ({"train": {"checkpoint_every_steps": -1}}, "train.checkpoint_every_steps"),
        ({"loss": {"sig_weight": 0.0, "grad_weight": 0.0}}, "not both 0"),
        ({"loss": {"grad_scales": 0}}, "loss.grad_scales"),
        ({"loss": {"max_depth_m": 0.0}}, "loss.max_depth_m"),
        ({"augment": {"p_zoom": 1.5}}, "augment.p_zoom"),
        ({"augment": {"max_zoom": 0.9}}, "augment.max_zoom"),
        ({"augment": {"noise_std": -1.0}}, "augment.noise_std"),
        ({"eval": {"band_m": [2.0, 1.0]}}, "eval.band_m"),
    ],
)
def test_rules_name_the_key(doc, what):
    with pytest.raises(ConfigError, match="expected") as e:
        train_config_from_dict(doc)
    assert what in str(e.value)
