"""The recipe's data commands (`byogg train export`) name the camera a folder was rendered with."""

import json

from byogg.cli.train_cmd import _data_command


def _meta(folder, camera, width=None):
    folder.mkdir(parents=True)
    meta = {
        "generator": "byogg.sim.depth_dataset",
        "seed": 41,
        "n_images": 30,
        "split": "known+procedural",
        "views": "handcam",
        "config": {"camera": camera, "width_px": width, "height_px": 240 if width else None},
    }
    (folder / "meta.json").write_text(json.dumps(meta))
    (folder / "intrinsics.txt").write_text("380 380 318 242\n640 480\n")
    return str(folder)


def test_data_command_names_the_camera(tmp_path):
    hannes = _data_command(_meta(tmp_path / "h", "hannes"), "train")
    assert "--camera" not in hannes["command"] and "intrinsics" not in hannes
    assert hannes["command"].startswith(
        "byogg synth depth-dataset --n 30 --seed 41 --split-objects known+procedural"
    )
    d435 = _data_command(_meta(tmp_path / "d", "d435", width=320), "train")
    assert "--camera d435 --size 320 240 --out" in d435["command"]
    other = _data_command(
        _meta(tmp_path / "k", "K_380.txt"), "train"
    )  # a file given relative to somewhere else
    assert f"--camera {tmp_path / 'k' / 'intrinsics.txt'} --out" in other["command"]
    assert other["intrinsics"] == "380 380 318 242\n640 480"
    assert _data_command("", "val") == {
        "role": "val",
        "folder": "",
        "generator": None,
        "seed": None,
        "n_images": None,
        "split": None,
    }
