"""Fuzzed weights files: the ``tiny`` depth ONNX model, safetensors (Contact-GraspNet's converted weights,
depth checkpoints) and torch checkpoints.

Small valid files of each format, then damaged: truncated, bytes mutated, a header field broken (a
safetensors header with a wrong dtype, shape, offsets past the end, a huge header length), keys
renamed or of the wrong shape, an ONNX graph with wrong input names or ranks, bad metadata. Loading
gives a model or one WeightsError line naming the file; never another exception or a hang.
"""

from __future__ import annotations

import json
import struct

import numpy as np
import onnx
import pytest
from fuzz_harness import FUZZ, Files, check_reader, mutated_bytes, weird_number
from hypothesis import given
from hypothesis import strategies as st
from onnx import TensorProto, helper

from byogg.depth.checkpoints import load_strict, read_checkpoint, unwrap_state_dict
from byogg.depth.tiny import TinyDepth, TinyDepthConfig
from byogg.errors import ByoggError
from byogg.grasp.contact_graspnet.weights import load_weights_file

torch = pytest.importorskip("torch")
safetensors_torch = pytest.importorskip("safetensors.torch")


def onnx_model(*, names=("image", "intrinsics"), ranks=(4, 2), out=("depth", 4), meta: str | None = "64 48") -> bytes:
    """A tiny model of the ``tiny`` ONNX contract: depth = mean over the colour channels (+ 0 x intrinsics)."""
    dims = {2: ["N", 4], 4: ["N", 3, "H", "W"]}
    ins = [helper.make_tensor_value_info(n, TensorProto.FLOAT, dims.get(r, ["N"] * r))
           for n, r in zip(names, ranks, strict=False)]  # a model with one input: names shorter than ranks
    outp = helper.make_tensor_value_info(out[0], TensorProto.FLOAT, ["N", 1, "H", "W"][: out[1]])
    node = helper.make_node("ReduceMean", [names[0]], [out[0]], keepdims=1, axes=[1])
    model = helper.make_model(helper.make_graph([node], "tiny", ins, [outp]), opset_imports=[helper.make_opsetid("", 13)])
    if meta is not None:
        onnx.helper.set_model_props(model, {"input_size_wh": meta})
    return model.SerializeToString()


def safetensors_file(tensors: dict[str, np.ndarray]) -> bytes:
    return safetensors_torch.save({k: torch.from_numpy(v) for k, v in tensors.items()})


MODULE = torch.nn.Linear(3, 2)
SD = {k: v.detach().numpy().copy() for k, v in MODULE.state_dict().items()}


def torch_file(obj) -> bytes:
    import io

    buf = io.BytesIO()
    torch.save(obj, buf)
    return buf.getvalue()


def _safetensors_header_damage(data: bytes, draw) -> bytes:
    n = struct.unpack("<Q", data[:8])[0]
    header = json.loads(data[8:8 + n])
    key = draw(st.sampled_from(sorted(k for k in header if k != "__metadata__")))
    field = draw(st.sampled_from(["dtype", "shape", "data_offsets", "length"]))
    if field == "length":
        return struct.pack("<Q", draw(st.sampled_from([0, 1, 2**63, 2**40, n + 1]))) + data[8:]
    header[key][field] = draw(st.one_of(weird_number(), st.lists(st.integers(-5, 2**40), max_size=3),
                                        st.sampled_from(["F16", "I64", "BOOL", "X9"])))
    body = json.dumps(header).encode()
    return struct.pack("<Q", len(body)) + body + data[8 + n:]


@st.composite
def damaged_weights(draw) -> tuple[str, Files]:
    kind = draw(st.sampled_from(["onnx", "safetensors", "torch"]))
    how = draw(st.sampled_from(["bytes", "structure"]))
    if kind == "onnx":
        if how == "structure":
            data = onnx_model(names=draw(st.sampled_from([("image", "intrinsics"), ("img", "intrinsics"), ("image",)])),
                              ranks=draw(st.sampled_from([(4, 2), (3, 2), (4, 4)])),
                              out=draw(st.sampled_from([("depth", 4), ("depth", 3), ("d", 4)])),
                              meta=draw(st.one_of(st.none(), st.sampled_from(["64 48", "8 8", "x", "", "1e9 2"]),
                                                  st.text(max_size=8))))
        else:
            data = draw(mutated_bytes(onnx_model()))
        return "onnx", Files({"w.onnx": data})
    if kind == "safetensors":
        sd = dict(SD)
        if how == "structure" and draw(st.booleans()):
            data = _safetensors_header_damage(safetensors_file(sd), draw)
        elif how == "structure":
            k = draw(st.sampled_from(sorted(sd)))
            sd[k + draw(st.sampled_from(["", ".x"]))] = np.zeros(draw(st.lists(st.integers(0, 3), max_size=3)),
                                                                 np.float32)
            data = safetensors_file(sd)
        else:
            data = draw(mutated_bytes(safetensors_file(sd), keep_header=8))
        return "safetensors", Files({"w.safetensors": data})
    obj = {"model": {k: torch.from_numpy(v) for k, v in SD.items()}}
    if how == "structure":
        choice = draw(st.sampled_from(["rename", "shape", "wrap", "not_dict", "empty"]))
        inner = obj["model"]
        if choice == "rename":
            inner["other"] = inner.pop("weight")
        elif choice == "shape":
            inner["bias"] = torch.zeros(draw(st.integers(0, 5)))
        elif choice == "wrap":
            obj = {draw(st.sampled_from(["state_dict", "module", "x"])): inner}
        elif choice == "not_dict":
            obj = [1, 2, 3]
        else:
            obj = {}
        data = torch_file(obj)
    else:
        data = draw(mutated_bytes(torch_file(obj)))
    return "torch", Files({"w.pt": data})


def _load(kind: str, path):
    if kind == "onnx":
        return TinyDepth(TinyDepthConfig(weights=str(path), warmup=True, threads=1))
    if kind == "safetensors":
        try:
            sd = read_checkpoint(path, layout="a Linear(3, 2)", source="tests")
            load_strict(torch.nn.Linear(3, 2), unwrap_state_dict(sd, path=path, layout="a Linear(3, 2)"), path=path,
                        layout="a Linear(3, 2)", what="Linear(3, 2)")
        except ByoggError:
            pass  # the depth checkpoints' reader refused it; the Contact-GraspNet reader must too
        return load_weights_file(path)
    sd = read_checkpoint(path, layout="a Linear(3, 2)", source="tests")
    module = torch.nn.Linear(3, 2)
    load_strict(module, unwrap_state_dict(sd, path=path, layout="a Linear(3, 2)"), path=path, layout="a Linear(3, 2)",
                what="Linear(3, 2)")
    return module


def test_the_undamaged_files_load(tmp_path):
    (tmp_path / "w.onnx").write_bytes(onnx_model())
    assert TinyDepth(TinyDepthConfig(weights=str(tmp_path / "w.onnx"), threads=1)).input_size_wh == (64, 48)
    (tmp_path / "w.pt").write_bytes(torch_file({"model": {k: torch.from_numpy(v) for k, v in SD.items()}}))
    assert torch.equal(_load("torch", tmp_path / "w.pt").bias, torch.from_numpy(SD["bias"]))


@FUZZ
@given(case=damaged_weights())
def test_a_damaged_weights_file_loads_or_fails_in_one_line_naming_it(tmp_path_factory, case):
    kind, files = case
    root = tmp_path_factory.mktemp(kind)
    (name, data), = files.items()
    path = root / name
    path.write_bytes(data)
    check_reader(f"weights_{kind}", lambda: _load(kind, path), names=[path])
