"""The port's module tree against the official checkpoint layout, random-weight parity with the reference modules, loading."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

torch = pytest.importorskip("torch")

from byogg.errors import WeightsError  # noqa: E402
from byogg.odometry.base import ODOMETRY  # noqa: E402
from byogg.odometry.dpvo.net import DPVONet, normalise_image  # noqa: E402
from byogg.odometry.dpvo.weights import (  # noqa: E402
    expected_layout,
    load_network,
    official_state_dict,
    seeded_state_dict,
)

FIX = Path(__file__).resolve().parents[2] / "fixtures"


def test_module_tree_is_the_official_layout():
    manifest = json.loads((FIX / "dpvo_layout.json").read_text())["keys"]
    ours = {f"module.{k}": list(v) for k, v in expected_layout().items()}
    assert ours == manifest
    assert sum(np.prod(s) for s in manifest.values()) == 3_384_324


def test_random_weights_reproduce_the_reference_modules():
    fx = np.load(FIX / "dpvo_parity.npz")
    net = DPVONet().eval()
    net.load_state_dict(seeded_state_dict(int(fx["seed"])), strict=True)
    t = torch.from_numpy
    with torch.no_grad():
        fmap, imap = net.patchify(normalise_image(t(fx["image_bgr_u8"]))[None])
        out, delta, weight = net.update(t(fx["net"]), t(fx["inp"]), t(fx["corr"]), t(fx["ii"]), t(fx["jj"]), t(fx["kk"]))
    np.testing.assert_allclose(fmap.numpy(), fx["fmap"], atol=2e-5, rtol=0)
    np.testing.assert_allclose(imap.numpy(), fx["imap"], atol=2e-5, rtol=0)
    np.testing.assert_allclose(out.numpy(), fx["net_out"], atol=2e-5, rtol=0)
    np.testing.assert_allclose(delta.numpy(), fx["delta"], atol=2e-5, rtol=0)
    np.testing.assert_allclose(weight.numpy(), fx["weight"], atol=2e-5, rtol=0)


def test_an_official_layout_checkpoint_loads_strictly(tmp_path):
    src = DPVONet()
    src.load_state_dict(seeded_state_dict(5))
    path = tmp_path / "dpvo.pth"
    sd = official_state_dict(src)
    assert "module.update.lmbda" in sd and all(k.startswith("module.") for k in sd)
    torch.save(sd, path)
    net = load_network(path)
    for k, v in src.state_dict().items():
        assert torch.equal(net.state_dict()[k], v), k


def test_a_wrong_checkpoint_is_one_line(tmp_path):
    sd = official_state_dict(DPVONet())
    del sd["module.update.d.1.bias"]
    sd["module.update.corr.0.weight"] = torch.zeros(384, 881)
    path = tmp_path / "bad.pth"
    torch.save(sd, path)
    with pytest.raises(WeightsError) as err:
        load_network(path)
    msg = str(err.value)
    assert "\n" not in msg and "1 missing keys (update.d.1.bias)" in msg and "update.corr.0.weight (384, 881) vs (384, 882)" in msg


def test_a_missing_file_names_where_the_weights_come_from(tmp_path):
    with pytest.raises(WeightsError, match=r"not found: .*nothing\.pth.*models\.zip.*hsp-iit/byogg") as err:
        ODOMETRY.create("dpvo", weights=str(tmp_path / "nothing.pth"))
    assert "\n" not in str(err.value)
