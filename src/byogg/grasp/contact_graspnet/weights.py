"""NVIDIA's Contact-GraspNet checkpoint: its variable layout, the TF1 -> safetensors conversion, strict loading.

Layout: the network's TF variables (``layer1/conv0_0/weights`` (1, 1, 3, 32), ``.../biases``,
``.../bn/{gamma,beta,moving_mean,moving_variance}``; conv1d heads ``fc1/weights`` (1, 128, 128), ...) are
stored under the same names with ``.`` for ``/`` and the same shapes and float32 values (see
:mod:`byogg.grasp.contact_graspnet.net`). A TF checkpoint also holds the optimiser's slots (``*/Adam``,
``*/Adam_1``), its step counters (``Variable``, ``beta1_power``, ``beta2_power``) and nothing else of the
model; those are skipped. Anything else under the model's scopes, a missing variable or a shape that
differs fails the conversion (and the loading) with one line naming the keys.

PyTorch checkpoints of other Contact-GraspNet ports (elchun/contact_graspnet_pytorch's ``model.pt``
and the wrappers of it) are refused: that network was retrained with another architecture (xyz fed
twice to the first layer: 6 input channels; the feature-propagation MLPs in reverse order and the
``[skip, interpolated]`` concatenation; BatchNorm eps 1e-5; a random FPS start), so its weights neither
map onto NVIDIA's variables nor reproduce NVIDIA's network.

The conversion needs ``tensorflow`` (the ``convert`` extra) and ``safetensors``; loading needs torch.
"""

from __future__ import annotations

import os
import re
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from byogg.errors import WeightsError, check_weights_layout, require_package
from byogg.grasp.contact_graspnet.config import CGN_WEIGHTS_SOURCE, CGNArchitecture

__all__ = [
    "FORMAT",
    "expected_variables",
    "find_checkpoint",
    "read_tf_checkpoint",
    "select_model_variables",
    "check_layout",
    "convert_checkpoint",
    "load_weights_file",
    "checkpoint_settings",
]

FORMAT = "byogg-contact-graspnet-tf1"
"""``format`` entry of the safetensors metadata."""

LAYOUT = "NVIDIA's TF variables (layer1..4, fa_layer1..3, fc1*, fc2*, fc3*) as a safetensors file"
_MODEL_SCOPES = re.compile(r"^(layer[1-4]|fa_layer[1-3]|fc\d+(_app|_off|_seg)?)/")
_OPTIMISER = re.compile(r"/(Adam|Adam_\d+|Momentum|ExponentialMovingAverage)$")
_PT_SUFFIXES = (".pt", ".pth", ".tar", ".ckpt.pt", ".bin")
_PT_REFUSAL = (
    "is a PyTorch checkpoint; Contact-GraspNet ports trained in PyTorch (elchun/contact_graspnet_pytorch's "
    "model.pt and its wrappers) are another, retrained network (6-channel first layer, reversed "
    "feature-propagation MLPs, [skip, interpolated] order, BatchNorm eps 1e-5, random FPS start) whose "
    "weights do not map onto NVIDIA's; convert NVIDIA's TF checkpoint instead"
)


def _conv(out: dict[str, tuple[int, ...]], scope: str, cin: int, cout: int, *, conv1d: bool, bn: bool) -> None:
    out[f"{scope}/weights"] = (1, cin, cout) if conv1d else (1, 1, cin, cout)
    out[f"{scope}/biases"] = (cout,)
    if bn:
        for v in ("gamma", "beta", "moving_mean", "moving_variance"):
            out[f"{scope}/bn/{v}"] = (cout,)


def expected_variables(arch: CGNArchitecture | None = None) -> dict[str, tuple[int, ...]]:
    """The model's TF variable names -> shapes, in graph order (what ``get_model`` creates)."""
    a = arch or CGNArchitecture()
    out: dict[str, tuple[int, ...]] = {}
    cin, outs = 0, []
    for i in range(3):
        total = 0
        for s, widths in enumerate(a.sa_mlps[i]):
            c = cin + 3
            for j, w in enumerate(widths):
                _conv(out, f"layer{i + 1}/conv{s}_{j}", c, w, conv1d=False, bn=True)
                c = w
            total += c
        outs.append(total)
        cin = total
    c = cin + 3
    for j, w in enumerate(a.sa_all_mlp):
        _conv(out, f"layer4/conv{j}", c, w, conv1d=False, bn=True)
        c = w
    for k, skip in enumerate((outs[2], outs[1], outs[0])):
        c = c + skip
        for j, w in enumerate(a.fp_mlps[k]):
            _conv(out, f"fa_layer{k + 1}/conv_{j}", c, w, conv1d=False, bn=True)
            c = w
    h = a.head_width
    for first, second, n in (("fc1", "fc3", 3), ("fc1_app", "fc3_app", 3), ("fc1_off", "fc2_off", a.n_offset_bins), ("fc1_seg", "fc2_seg", 1)):
        _conv(out, first, c, h, conv1d=True, bn=True)
        _conv(out, second, h, n, conv1d=True, bn=False)
    return out


def check_layout(
    shapes: Mapping[str, tuple[int, ...]], expected: Mapping[str, tuple[int, ...]], *, path: str | Path, what: str
) -> None:
    """Raise one :class:`WeightsError` line when ``shapes`` (names with ``/``) is not exactly ``expected``."""
    check_weights_layout(shapes, expected, path=path, what=what)


def _refuse_torch(p: Path) -> None:
    """Raise for a PyTorch checkpoint (by name, or a zip / pickle header)."""
    if not p.is_file():
        return
    with open(p, "rb") as fh:
        head = fh.read(2)
    if p.name.endswith(_PT_SUFFIXES) or head in (b"PK", b"\x80\x02"):
        raise WeightsError(f"{p} {_PT_REFUSAL}")


def find_checkpoint(path: str | Path) -> str:
    """The TF checkpoint prefix in a folder (its ``checkpoint`` file, else the newest ``*.index``) or given as a prefix.

    Raises:
        WeightsError: nothing there (naming where NVIDIA's weights come from), or a PyTorch file.
    """
    p = Path(path)
    _refuse_torch(p)
    if p.is_dir():
        torch_files = sorted(p.glob("*.pt")) + sorted(p.glob("*.pth"))
        if torch_files and not list(p.glob("*.index")):
            _refuse_torch(torch_files[0])
        named = p / "checkpoint"
        if named.is_file():
            m = re.search(r'model_checkpoint_path:\s*"([^"]+)"', named.read_text(errors="replace"))
            if m:
                prefix = Path(m.group(1))
                prefix = prefix if prefix.is_absolute() else p / prefix
                if Path(f"{prefix}.index").is_file():
                    return str(prefix)
        idx = sorted(p.glob("*.index"), key=lambda q: q.stat().st_mtime)
        if idx:
            return str(idx[-1])[: -len(".index")]
    elif Path(f"{p}.index").is_file():
        return str(p)
    elif p.suffix == ".index" and p.is_file():
        return str(p)[: -len(".index")]
    raise WeightsError(f"no TF checkpoint (model.ckpt-*.index) at {p}; official weights: {CGN_WEIGHTS_SOURCE}")


def read_tf_checkpoint(prefix: str) -> dict[str, np.ndarray]:
    """Every variable of a TF (1 or 2) checkpoint as numpy arrays (needs tensorflow: the ``convert`` extra)."""
    os.environ.setdefault("TF_CPP_MIN_LOG_LEVEL", "2")  # TF's start-up log lines
    tf = require_package("tensorflow", "convert")
    try:
        reader = tf.train.load_checkpoint(prefix)
        names = sorted(reader.get_variable_to_shape_map())
        return {n: np.asarray(reader.get_tensor(n)) for n in names}
    except Exception as exc:  # TF raises many error types for unreadable files
        msg = (str(exc).strip().splitlines() or [type(exc).__name__])[0][:160]
        raise WeightsError(f"{prefix}: cannot be read as a TF checkpoint ({type(exc).__name__}: {msg})") from exc


def select_model_variables(variables: Mapping[str, np.ndarray]) -> tuple[dict[str, np.ndarray], list[str]]:
    """Split a checkpoint into the model's variables and the skipped rest (optimiser slots, step counters)."""
    model, skipped = {}, []
    for name, v in variables.items():
        if _MODEL_SCOPES.match(name) and not _OPTIMISER.search(name):
            model[name] = v
        else:
            skipped.append(name)
    return model, skipped


def convert_checkpoint(
    ckpt: str | Path, out: str | Path, *, arch: CGNArchitecture | None = None
) -> tuple[int, int, dict[str, str]]:
    """NVIDIA's TF checkpoint (folder or prefix) -> a float32 safetensors file of the model's variables.

    The file is written only when the layout is complete (to a temporary name, then renamed). The
    checkpoint folder's ``config.yaml``, when there, is kept in the metadata (``config_yaml``).

    Returns:
        ``(model tensors written, variables skipped, metadata)``.

    Raises:
        WeightsError: missing checkpoint, PyTorch file, missing/unexpected/mis-shaped variables.
    """
    st = require_package("safetensors.numpy", "convert")
    prefix = find_checkpoint(ckpt)
    model, skipped = select_model_variables(read_tf_checkpoint(prefix))
    check_layout({k: v.shape for k, v in model.items()}, expected_variables(arch), path=prefix, what="Contact-GraspNet")
    tensors = {k.replace("/", "."): np.ascontiguousarray(v, dtype=np.float32) for k, v in model.items()}
    meta = {"format": FORMAT, "source": Path(prefix).name}
    cfg = Path(ckpt if Path(ckpt).is_dir() else Path(prefix).parent) / "config.yaml"
    if cfg.is_file():
        meta["config_yaml"] = cfg.read_text(errors="replace")
    dst = Path(out)
    tmp = dst.with_name(dst.name + ".part")
    st.save_file(tensors, str(tmp), metadata=meta)
    tmp.replace(dst)
    return len(tensors), len(skipped), meta


def load_weights_file(path: str | Path, arch: CGNArchitecture | None = None) -> dict[str, Any]:
    """Read a converted safetensors file as a torch state dict, checked against the architecture.

    Raises:
        WeightsError: missing file (naming where NVIDIA's weights come from), a PyTorch checkpoint (refused,
            see the module docstring), an unreadable file, or a layout that does not fit.
    """
    p = Path(path)
    if not str(path) or not p.is_file():
        raise WeightsError(
            f"contact_graspnet weights file not found: {str(path) or '(none given)'}; official weights: {CGN_WEIGHTS_SOURCE}"
        )
    if p.suffix != ".safetensors":
        _refuse_torch(p)
    st = require_package("safetensors.torch", "torch")
    try:
        sd = st.load_file(str(p), device="cpu")
    except Exception as exc:  # format errors of every kind
        msg = (str(exc).strip().splitlines() or [type(exc).__name__])[0][:160]
        raise WeightsError(f"{p}: cannot be read as safetensors ({type(exc).__name__}: {msg}); expected {LAYOUT}") from exc
    check_layout(
        {k.replace(".", "/"): tuple(v.shape) for k, v in sd.items()}, expected_variables(arch), path=p, what="Contact-GraspNet"
    )
    return {k: v.float() for k, v in sd.items()}


_SETTINGS = {  # config.yaml key -> ContactGraspNetConfig field
    "gripper_width": "gripper_width_m",
    "extra_opening": "extra_opening_m",
    "first_thres": "first_threshold",
    "second_thres": "second_threshold",
    "max_farthest_points": "max_farthest_points",
    "num_samples": "num_grasps",
    "bin_vals": "bin_vals",
}


def checkpoint_settings(config_yaml: str) -> dict[str, float | int | str]:
    """The inference settings a checkpoint's ``config.yaml`` states, under ``ContactGraspNetConfig`` field names.

    Read line by line (``key: value``, the first occurrence of each key; no YAML parser needed).
    """
    out: dict[str, float | int | str] = {}
    for line in config_yaml.splitlines():
        m = re.match(r"^\s*([a-z_]+):\s*([^\s#]+)\s*$", line)
        if m and m.group(1) in _SETTINGS and _SETTINGS[m.group(1)] not in out:
            raw = m.group(2)
            try:
                val: float | int | str = int(raw) if re.fullmatch(r"-?\d+", raw) else float(raw)
            except ValueError:
                val = raw.strip("'\"")
            out[_SETTINGS[m.group(1)]] = val
    return out
