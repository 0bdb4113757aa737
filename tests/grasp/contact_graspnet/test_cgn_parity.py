"""byogg's Contact-GraspNet against NVIDIA's original TF graph (fixture from scripts/cgn_parity_fixture.py).

The fixture holds a random-weight checkpoint of the original model, converted by byogg's converter, a
fixed camera-frame scene and every output of the original on it: the network's end points, its 4x4
grasps and width bins, and what its ``predict_grasps`` selects. No TensorFlow needed here.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

torch = pytest.importorskip("torch")

from byogg.grasp.contact_graspnet.config import OFFSET_BIN_EDGES_M, CGNArchitecture, ContactGraspNetConfig  # noqa: E402
from byogg.grasp.contact_graspnet.generator import ContactGraspNetGenerator  # noqa: E402
from byogg.grasp.contact_graspnet.net import ContactGraspNet, bin_values  # noqa: E402
from byogg.grasp.contact_graspnet.postprocess import build_grasps  # noqa: E402
from byogg.grasp.contact_graspnet.weights import load_weights_file  # noqa: E402

FIXTURES = Path(__file__).resolve().parents[2] / "fixtures"
WEIGHTS = FIXTURES / "cgn_parity_weights.safetensors"
TOL = 1e-4
NET_KEYS = ("pred_points", "grasp_dir_head", "approach_dir_head", "binary_seg_head", "binary_seg_pred", "grasp_offset_head", "grasp_offset_pred")


@pytest.fixture(scope="module")
def ref() -> dict:
    with np.load(FIXTURES / "cgn_parity.npz") as d:
        out = {k: d[k] for k in d.files}
    out["meta"] = json.loads(str(out["meta"]))
    return out


@pytest.fixture(scope="module")
def arch(ref: dict) -> CGNArchitecture:
    return CGNArchitecture(sa_npoints=tuple(ref["meta"]["npoints"]))


@pytest.fixture(scope="module")
def ours(ref: dict, arch: CGNArchitecture) -> dict:
    net = ContactGraspNet(arch).eval()
    net.load_state_dict(load_weights_file(WEIGHTS, arch), strict=True)
    with torch.inference_mode():
        out = net(torch.from_numpy(ref["net_input"])[None])
    return {k: v[0].numpy() for k, v in out.items()}


@pytest.mark.parametrize("key", NET_KEYS)
def test_network_outputs_match_original(ref: dict, ours: dict, key: str) -> None:
    err = float(np.abs(ours[key] - ref[f"net_{key}"]).max())
    assert err <= TOL, f"{key}: max |byogg - TF| = {err:.3g}"


def test_grasps_and_width_bins_match_original(ref: dict, ours: dict) -> None:
    """``offset_bin_pred_vals`` and ``grasp_preds`` (network frame, centred) of the original's estimator."""
    vals = bin_values(OFFSET_BIN_EDGES_M, "max", 0.08, 0.005)[np.argmax(ours["grasp_offset_head"], axis=1)]
    np.testing.assert_array_equal(vals, ref["net_offset_bin_pred_vals"])
    T = build_grasps(ours["approach_dir_head"], ours["grasp_dir_head"], ours["pred_points"], vals)
    assert np.abs(T - ref["net_grasp_preds"]).max() <= TOL


def test_generator_reproduces_predict_grasps(ref: dict, arch: CGNArchitecture) -> None:
    """Axis flip, centring, selection (150 above 0.23, filled to 200 above 0.19), widths: as the original."""
    gen = ContactGraspNetGenerator(
        ContactGraspNetConfig(weights=str(WEIGHTS), num_points=ref["meta"]["num_points"], architecture=arch, device="cpu")
    )
    pred = gen.forward(ref["input_cam"])
    assert pred.selected.size == ref["sel_scores"].size > 0
    np.testing.assert_array_equal(pred.contacts_m[pred.selected], ref["sel_contacts"])
    gs = gen.to_grasp_set(pred)
    assert np.abs(gs.poses() - ref["sel_grasps"]).max() <= TOL
    assert np.abs(gs.scores - ref["sel_scores"]).max() <= TOL
    np.testing.assert_allclose(gs.widths_m, ref["sel_openings"], atol=1e-7)
    # the selection exercised both thresholds
    assert (ref["sel_scores"] <= 0.23).any() and (ref["sel_scores"] > 0.23).any()


def test_fixture_is_recorded_with_its_errors(ref: dict) -> None:
    errs = ref["meta"]["max_errors"]
    assert max(v for k, v in errs.items() if k != "selection_count") <= TOL and errs["selection_count"] == 0
