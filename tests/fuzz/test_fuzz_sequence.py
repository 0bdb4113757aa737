"""Fuzzed sequence folders (``open_sequence`` and its frames, docs/design.md "File contracts").

A valid three-frame folder (rgb, depth, intrinsics, poses, emg, meta), then one of its files damaged:
a field broken (wrong type, NaN, huge, missing, wrong shape or bit depth, a header claiming a huge
image) or its bytes mutated. Opening it and reading every frame either works, with outputs that keep
the contract, or raises one of the project's errors in one line naming the file.
"""

from __future__ import annotations

import io
import json
import struct
import zlib
from pathlib import Path

import cv2
import numpy as np
from fuzz_harness import FUZZ, Files, check_reader, mutated_bytes, weird_number
from hypothesis import given
from hypothesis import strategies as st
from PIL import Image

from byogg.io.sequence import open_sequence

W, H, N = 16, 12, 3
FILES = ["rgb/000000.png", "rgb/000002.png", "depth/000001.png", "intrinsics.txt", "poses.txt", "emg.csv",
         "meta.json"]


def _png(img: np.ndarray) -> bytes:
    ok, buf = cv2.imencode(".png", img)
    assert ok
    return buf.tobytes()


def png_claiming(width: int, height: int, *, bit_depth: int = 8, colour: int = 2) -> bytes:
    """A PNG whose header claims ``width`` x ``height`` pixels, with one tiny compressed row of data."""
    def chunk(kind: bytes, data: bytes) -> bytes:
        return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data) & 0xFFFFFFFF)

    ihdr = struct.pack(">IIBBBBB", width, height, bit_depth, colour, 0, 0, 0)
    return b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", ihdr) + chunk(b"IDAT", zlib.compress(b"\0" * 64)) + chunk(b"IEND", b"")


def valid_files(rng: np.random.Generator) -> dict[str, bytes]:
    files: dict[str, bytes] = {}
    for i in range(N):
        files[f"rgb/{i:06d}.png"] = _png(rng.integers(0, 256, (H, W, 3), dtype=np.uint8))
        files[f"depth/{i:06d}.png"] = _png(rng.integers(0, 3000, (H, W), dtype=np.uint16))
    files["intrinsics.txt"] = f"12.5 12.5 {W / 2} {H / 2}\n{W} {H}\n".encode()
    files["poses.txt"] = "".join(f"{i / 30:.6f} {0.01 * i} 0 0 0 0 0 1\n" for i in range(N)).encode()
    files["emg.csv"] = ("t_s,open,close\n" + "".join(f"{i * 0.01:.3f},0.1,0.2\n" for i in range(20))).encode()
    files["meta.json"] = json.dumps({"fps": 30, "n_frames": N, "timestamps": [i / 30 for i in range(N)]}).encode()
    return files


def _text_field(text: str, draw) -> str:
    """Replace one whitespace- or comma-separated token of ``text`` by a weird value, or drop or add one."""
    lines = text.splitlines()
    li = draw(st.integers(0, len(lines) - 1))
    sep = "," if "," in lines[li] else " "
    toks = lines[li].split(sep)
    how = draw(st.sampled_from(["replace", "drop", "add", "drop_line", "dup_line"]))
    ti = draw(st.integers(0, len(toks) - 1))
    if how == "replace":
        toks[ti] = str(draw(weird_number()))
    elif how == "drop":
        del toks[ti]
    elif how == "add":
        toks.insert(ti, str(draw(weird_number())))
    if how == "drop_line":
        del lines[li]
    elif how == "dup_line":
        lines.insert(li, lines[li])
    else:
        lines[li] = sep.join(toks)
    return "\n".join(lines) + "\n"


@st.composite
def damaged_folder(draw) -> tuple[dict[str, bytes | None], str]:
    files: dict[str, bytes | None] = dict(valid_files(np.random.default_rng(draw(st.integers(0, 2**32 - 1)))))
    name = draw(st.sampled_from(FILES))
    kind = draw(st.sampled_from(["bytes", "field", "missing"]))
    data = files[name]
    assert data is not None
    if kind == "missing":
        files[name] = None
    elif kind == "bytes":
        files[name] = draw(mutated_bytes(data, keep_header=33 if name.endswith(".png") else 0))
    elif name.endswith(".png"):
        depth = name.startswith("depth")
        how = draw(st.sampled_from(["bomb", "size", "bits", "channels", "empty", "jpeg_bytes", "folder"]))
        if how == "bomb":
            files[name] = png_claiming(draw(st.sampled_from([60000, 30000, 2**31 - 1, 0, 1])),
                                       draw(st.sampled_from([60000, 12, 2**31 - 1, 0])),
                                       bit_depth=16 if depth else 8, colour=0 if depth else 2)
        elif how == "size":
            h, w = draw(st.integers(1, 40)), draw(st.integers(1, 40))
            files[name] = _png(np.zeros((h, w) if depth else (h, w, 3), np.uint16 if depth else np.uint8))
        elif how == "bits":
            files[name] = _png(np.zeros((H, W), np.uint8) if depth else np.zeros((H, W, 3), np.uint16))
        elif how == "channels":
            c = draw(st.sampled_from([1, 2, 4]))
            if c == 2:  # grey + alpha: OpenCV writes no such PNG
                buf = io.BytesIO()
                Image.fromarray(np.zeros((H, W, 2), np.uint8), "LA").save(buf, format="PNG")
                files[name] = buf.getvalue()
            else:
                files[name] = _png(np.zeros((H, W, c) if c > 1 else (H, W), np.uint16 if depth else np.uint8))
        elif how == "empty":
            files[name] = b""
        elif how == "jpeg_bytes":
            files[name] = cv2.imencode(".jpg", np.zeros((H, W, 3), np.uint8))[1].tobytes()
        else:
            files[name + "/"] = b""  # a folder where a file should be
            files[name] = None
    elif name == "meta.json":
        meta = json.loads(data)
        how = draw(st.sampled_from(["fps", "timestamps", "stamp", "type", "deep", "utf8", "n_frames"]))
        if how == "fps":
            meta["fps"] = draw(weird_number())
        elif how == "n_frames":  # a recording's checkpoint: fewer frames indexed than there are
            meta["n_frames"] = k = draw(st.integers(0, N))
            meta["timestamps"] = meta["timestamps"][:k] if draw(st.booleans()) else draw(st.lists(weird_number()))
        elif how == "timestamps":
            meta["timestamps"] = draw(st.one_of(weird_number(), st.lists(weird_number(), max_size=5)))
        elif how == "stamp":
            meta["timestamps"][draw(st.integers(0, N - 1))] = draw(weird_number())
        elif how == "type":
            meta = draw(st.sampled_from([[], "x", 3, None]))
        if how == "deep":
            files[name] = b"[" * 100_000 + b"]" * 100_000
        elif how == "utf8":
            files[name] = b'{"fps": 30, "note": "\xff\xfe"}'
        else:
            files[name] = json.dumps(meta).encode()
    else:
        files[name] = _text_field(data.decode(), draw).encode()
    return Files(files), name


def _write(root: Path, files: dict[str, bytes | None]) -> None:
    for rel, data in files.items():
        p = root / rel
        if rel.endswith("/"):
            p.mkdir(parents=True, exist_ok=True)
            continue
        p.parent.mkdir(parents=True, exist_ok=True)
        if data is not None:
            p.write_bytes(data)


def open_and_read(root: Path):
    seq = open_sequence(root)
    frames = list(seq.frames())
    return seq, frames


def check_outputs(seq, frames) -> None:
    """What an opened sequence promises: frames of the intrinsics' size, depth finite and >= 0, rotations
    orthonormal, times finite and increasing, EMG finite."""
    k = seq.intrinsics
    assert len(frames) == len(seq)
    for f in frames:
        assert f.image_rgb_u8.shape == (k.height_px, k.width_px, 3) and f.image_rgb_u8.dtype == np.uint8
        if f.depth_sensor_m is not None:
            assert f.depth_sensor_m.shape == (k.height_px, k.width_px) and np.all(f.depth_sensor_m >= 0)
    t = np.array([seq.timestamp_s(i) for i in range(len(seq))])
    assert np.all(np.isfinite(t)) and np.all(np.diff(t) > 0) and np.isfinite(seq.fps) and seq.fps > 0
    if seq.poses_gt is not None:
        R = seq.poses_gt[:, :3, :3]
        assert np.all(np.isfinite(seq.poses_gt))
        np.testing.assert_allclose(R @ R.transpose(0, 2, 1), np.broadcast_to(np.eye(3), R.shape), atol=1e-6)
    if seq.emg is not None:
        assert np.all(np.isfinite(seq.emg))


@FUZZ
@given(case=damaged_folder())
def test_a_damaged_sequence_folder_opens_within_contract_or_fails_in_one_line(tmp_path_factory, case):
    files, name = case
    root = tmp_path_factory.mktemp("seq")
    _write(root, files)
    outcome, value = check_reader("sequence", lambda: open_and_read(root), names=[root])
    if outcome == "ok":
        check_outputs(*value)
