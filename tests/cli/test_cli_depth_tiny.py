"""`byogg depth`, `byogg eval depth`, `byogg train depth|export` on small data; bad input -> exit 2, nothing written."""

import csv
import json

import numpy as np
import pytest

from byogg.cli.main import main
from byogg.geometry.camera import HANNES_640x480
from byogg.io.calibration import write_intrinsics
from byogg.io.images import read_depth_png, write_depth_png, write_rgb

K = HANNES_640x480.scaled(128, 96)


@pytest.fixture()
def folder(tmp_path):
    """Four 128x96 frames with a plane's depth (rgb/, depth/, intrinsics.txt)."""
    root = tmp_path / "data"
    (root / "rgb").mkdir(parents=True)
    (root / "depth").mkdir()
    rng = np.random.default_rng(0)
    for i in range(4):
        write_rgb(root / "rgb" / f"f{i}.png", rng.integers(0, 255, (96, 128, 3), dtype=np.uint8))
        write_depth_png(root / "depth" / f"f{i}.png", np.full((96, 128), 0.5 + 0.2 * i))
    write_intrinsics(root / "intrinsics.txt", K)
    return root


def test_depth_writes_one_png_per_image(folder, tmp_path, capsys):
    out = tmp_path / "out"
    assert (
        main(
            [
                "depth",
                str(folder / "rgb"),
                "--model",
                "tiny",
                "--intrinsics",
                str(folder / "intrinsics.txt"),
                "--out",
                str(out),
                "--no-progress",
            ]
        )
        == 0
    )
    assert "4 depth maps" in capsys.readouterr().out
    assert sorted(p.name for p in out.iterdir()) == ["f0.png", "f1.png", "f2.png", "f3.png"]
    d = read_depth_png(out / "f0.png")
    assert d.shape == (96, 128)
    assert (d > 0).mean() > 0.5 and np.all(d <= 3.0)


def test_depth_bad_input_exit_2_nothing_written(folder, tmp_path, capsys):
    out = tmp_path / "out"
    empty = tmp_path / "empty"
    empty.mkdir()
    assert main(["depth", str(empty), "--intrinsics", str(folder / "intrinsics.txt"), "--out", str(out)]) == 2
    assert "no images" in capsys.readouterr().err
    assert (
        main(["depth", str(folder / "rgb"), "--intrinsics", str(tmp_path / "none.txt"), "--out", str(out)])
        == 2
    )
    assert "intrinsics file not found" in capsys.readouterr().err
    assert (
        main(
            [
                "depth",
                str(folder / "rgb"),
                "--intrinsics",
                str(folder / "intrinsics.txt"),
                "--out",
                str(out),
                "--weights",
                str(tmp_path / "none.onnx"),
            ]
        )
        == 2
    )
    err = capsys.readouterr().err
    assert "none.onnx" in err and len(err.strip().splitlines()) == 1
    write_rgb(folder / "rgb" / "zz.png", np.zeros((50, 60, 3), np.uint8))  # another size, last in order
    assert (
        main(
            ["depth", str(folder / "rgb"), "--intrinsics", str(folder / "intrinsics.txt"), "--out", str(out)]
        )
        == 2
    )
    assert "zz.png" in capsys.readouterr().err
    assert not out.exists()
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".out")]


def test_eval_depth_table_csv_json(folder, tmp_path, capsys):
    out = tmp_path / "ev"
    assert (
        main(
            [
                "eval",
                "depth",
                "--model",
                "tiny",
                "--data",
                str(folder),
                "--out",
                str(out),
                "--band",
                "0.2",
                "2.0",
            ]
        )
        == 0
    )
    printed = capsys.readouterr().out
    assert "AbsRel" in printed and "RMSE" in printed and "log10" in printed and "4 images" in printed
    rows = list(csv.DictReader((out / "per_image.csv").open()))
    assert [r["image"] for r in rows] == ["f0.png", "f1.png", "f2.png", "f3.png"]
    assert all(int(r["n_valid"]) == 96 * 128 for r in rows)
    rep = json.loads((out / "metrics.json").read_text())
    m = rep["metrics"]
    assert rep["model"] == "tiny" and rep["band_m"] == [0.2, 2.0] and m["n_images"] == 4
    assert m["abs_rel"] == pytest.approx(np.mean([float(r["abs_rel"]) for r in rows]))
    assert 0 <= m["delta1"] <= m["delta2"] <= m["delta3"] <= 1


def test_eval_depth_errors(folder, tmp_path, capsys):
    assert main(["eval", "depth", "--data", str(tmp_path), "--out", str(tmp_path / "ev")]) == 2
    assert "not a depth dataset" in capsys.readouterr().err
    assert main(["eval", "depth", "--data", str(folder), "--band", "2", "1"]) == 2
    assert "band" in capsys.readouterr().err
    assert main(["eval", "depth", "--model", "nope", "--data", str(folder)]) == 2
    assert "valid names" in capsys.readouterr().err
    assert main(["eval", "depth", "--model", "sensor", "--data", str(folder), "--weights", "x.onnx"]) == 2
    assert "takes no weights" in capsys.readouterr().err
    assert not (tmp_path / "ev").exists()


def test_train_cli_errors_and_export(folder, tmp_path, capsys):
    pytest.importorskip("torch")
    pytest.importorskip("onnx")
    bad = tmp_path / "bad.toml"
    bad.write_text("[train]\nepochz = 1\n")
    assert (
        main(["train", "depth", "--data", str(folder), "--config", str(bad), "--out", str(tmp_path / "r")])
        == 2
    )
    assert "epochz" in capsys.readouterr().err
    cfg = tmp_path / "ok.toml"
    cfg.write_text(
        "[model.params]\nencoder_channels = [4, 8, 8, 8, 8]\nencoder_blocks = [0, 0, 0, 0, 0]\n"
        "decoder_channels = [4, 4, 4, 4]\n[data]\ninput_size_wh = [64, 48]\n"
        '[train]\nepochs = 1\nbatch_size = 2\ndevice = "cpu"\nnum_threads = 1\n'
    )
    run = tmp_path / "r"
    assert (
        main(
            [
                "train",
                "depth",
                "--data",
                str(folder),
                "--config",
                str(cfg),
                "--out",
                str(run),
                "--no-progress",
            ]
        )
        == 0
    )
    assert "trained 1 epochs" in capsys.readouterr().out
    ev = tmp_path / "ev"
    assert (
        main(["eval", "depth", "--data", str(folder), "--weights", str(run / "model.onnx"), "--out", str(ev)])
        == 0
    )
    capsys.readouterr()
    onnx = tmp_path / "m.onnx"
    assert (
        main(
            [
                "train",
                "export",
                str(run / "best.pt"),
                "--out",
                str(onnx),
                "--test-metrics",
                str(ev / "metrics.json"),
            ]
        )
        == 0
    )
    assert "max |onnx - torch|" in capsys.readouterr().out
    recipe = json.loads(onnx.with_suffix(".json").read_text())
    assert recipe["input_size_wh"] == [64, 48] and recipe["onnx_vs_torch_max_abs_m"] <= 1e-4
    assert recipe["config"]["train"]["epochs"] == 1 and recipe["seeds"]["train"] == 0
    assert recipe["test"]["metrics"]["n_images"] == 4 and [d["role"] for d in recipe["data"]] == [
        "train",
        "val",
        "test",
    ]
    # a second stage started from the first: the recipe records both
    cfg2 = tmp_path / "ft.toml"
    cfg2.write_text(
        cfg.read_text()
        .replace(
            "[model.params]",
            f'[model]\nencoder_checkpoint = "{run / "best.pt"}"\ndecoder = "checkpoint"\n'
            f'decoder_checkpoint = "{run / "best.pt"}"\n[model.params]',
        )
        .replace("[train]\n", "[train]\nseed = 5\n")
    )
    run2 = tmp_path / "r2"
    assert (
        main(
            [
                "train",
                "depth",
                "--data",
                str(folder),
                "--config",
                str(cfg2),
                "--out",
                str(run2),
                "--no-progress",
            ]
        )
        == 0
    )
    assert main(["train", "export", str(run2 / "best.pt"), "--out", str(tmp_path / "m2.onnx")]) == 0
    recipe2 = json.loads((tmp_path / "m2.json").read_text())
    assert recipe2["seeds"] == {"train": 5, "init_train": 0}
    assert recipe2["init_from"]["config"]["model"]["decoder"] == "random"
    # a third stage from the second: the whole chain, each stage's config and seed
    cfg3 = tmp_path / "ft3.toml"
    cfg3.write_text(
        cfg2.read_text().replace(str(run / "best.pt"), str(run2 / "best.pt")).replace("seed = 5", "seed = 7")
    )
    run3 = tmp_path / "r3"
    args3 = [
        "train",
        "depth",
        "--data",
        str(folder),
        "--config",
        str(cfg3),
        "--out",
        str(run3),
        "--no-progress",
    ]
    assert main(args3) == 0
    assert main(["train", "export", str(run3 / "best.pt"), "--out", str(tmp_path / "m3.onnx")]) == 0
    recipe3 = json.loads((tmp_path / "m3.json").read_text())
    assert recipe3["seeds"] == {"train": 7, "init_train": 5, "init_train_2": 0}
    assert recipe3["init_from"]["file"] == str(run2 / "best.pt")
    assert recipe3["init_from"]["init_from"]["file"] == str(run / "best.pt")
    assert recipe3["init_from"]["init_from"]["config"]["model"]["decoder"] == "random"
    assert "init_from" not in recipe3["init_from"]["init_from"]
    assert (
        main(
            [
                "depth",
                str(folder / "rgb"),
                "--weights",
                str(tmp_path / "m.onnx"),
                "--intrinsics",
                str(folder / "intrinsics.txt"),
                "--out",
                str(tmp_path / "d"),
            ]
        )
        == 0
    )
    assert len(list((tmp_path / "d").iterdir())) == 4
    assert main(["train", "export", str(folder / "intrinsics.txt"), "--out", str(tmp_path / "x.onnx")]) == 2
    assert "not a readable torch checkpoint" in capsys.readouterr().err


@pytest.mark.slow
def test_run_monocular_with_tiny(analytic_seq, tmp_path):
    """`byogg run SEQ --depth tiny`: the whole pipeline on predicted depth (no sensor depth read)."""
    root, _, _ = analytic_seq
    out = tmp_path / "run"
    assert main(["run", str(root), "--depth", "tiny", "--out", str(out)]) == 0
    res = json.loads((out / "result.json").read_text())
    assert res["components"]["depth"] == "tiny"
    assert res["status"] in {"grasped", "no_grasps", "tracking_lost", "not_reached"}
    assert res["timings_ms"]["depth"] > 0
    d0 = read_depth_png(out / "depth0.png")
    assert d0.shape == (240, 320) and (d0 > 0).mean() > 0.5
