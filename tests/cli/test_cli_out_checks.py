"""An --out that cannot be made is one line and exit code 2, before any work (inputs are not even read)."""

import pytest

from byogg.cli.main import main


def _commands(tmp_path, bad):
    """Each command with inputs that do not exist: without the --out check first, the error would name them."""
    missing = tmp_path / "missing"
    return {
        "depth": ["depth", str(missing), "--intrinsics", str(missing / "K.txt"), "--out", str(bad)],
        "train depth": ["train", "depth", "--config", str(missing / "c.toml"), "--out", str(bad)],
        "train import-onnx": [
            "train",
            "import-onnx",
            str(missing / "m.onnx"),
            "--data",
            str(missing),
            "--out",
            str(bad / "ck.pt"),
        ],
        "train export": ["train", "export", str(missing / "best.pt"), "--out", str(bad / "m.onnx")],
        "analyze pupil": ["analyze", "pupil", "--trials", str(missing / "t.csv"), "--out", str(bad)],
        "analyze trials": ["analyze", "trials", str(missing / "trials.csv"), "--out", str(bad)],
    }


@pytest.mark.parametrize(
    "command", ["depth", "train depth", "train import-onnx", "train export", "analyze pupil", "analyze trials"]
)
def test_out_under_a_file_is_one_line_before_any_work(command, tmp_path, capsys):
    a_file = tmp_path / "a_file"
    a_file.write_text("not a folder\n")
    bad = a_file / "out"
    assert main(_commands(tmp_path, bad)[command]) == 2
    captured = capsys.readouterr()
    lines = captured.err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("byogg: error: --out ") and "a_file" in lines[0], lines
    assert "missing" not in lines[0]  # the inputs were not looked at
    assert captured.out == ""
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a_file"]


def test_out_file_that_is_a_folder(tmp_path, capsys):
    """Commands whose --out is a file (a checkpoint, an ONNX file) refuse a folder there."""
    (tmp_path / "ck.pt").mkdir()
    assert main(["train", "import-onnx", "m.onnx", "--data", ".", "--out", str(tmp_path / "ck.pt")]) == 2
    assert "expected a file, got a folder" in capsys.readouterr().err
