"""The ``contact_graspnet`` generator's inference steps, and ``byogg run`` with it on a generated sequence.

The network weights are the committed random-weight parity fixture (its grasps mean nothing; the steps
around the network and the wiring are what is checked).
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

torch = pytest.importorskip("torch")

from byogg.cli.main import main  # noqa: E402
from byogg.errors import ConfigError  # noqa: E402
from byogg.grasp.base import GRASP, GraspGenerator  # noqa: E402
from byogg.grasp.contact_graspnet import postprocess as pp  # noqa: E402
from byogg.grasp.contact_graspnet.config import CGNArchitecture, ContactGraspNetConfig  # noqa: E402
from byogg.types import PointCloud  # noqa: E402

WEIGHTS = Path(__file__).resolve().parents[2] / "fixtures" / "cgn_parity_weights.safetensors"
SMALL = {"weights": str(WEIGHTS), "num_points": 1024, "device": "cpu", "architecture": CGNArchitecture(sa_npoints=(256, 64, 32))}


@pytest.fixture(scope="module")
def gen():
    return GRASP.create("contact_graspnet", **SMALL)


def _scene(rng: np.random.Generator, n: int = 3000) -> np.ndarray:
    table = np.stack([rng.uniform(-0.3, 0.3, n), rng.uniform(0.05, 0.15, n), rng.uniform(0.6, 0.9, n)], 1)
    box = rng.uniform([-0.05, -0.05, 0.55], [0.05, 0.05, 0.65], (n // 3, 3))
    far = rng.uniform([-1, -1, 2.0], [1, 1, 3.0], (200, 3))  # beyond z_range: removed before the network
    return np.concatenate([table, box, far]).astype(np.float32)


def test_generate_is_a_grasp_set_in_the_camera_frame(gen) -> None:
    assert isinstance(gen, GraspGenerator)
    pts = _scene(np.random.default_rng(0))
    cloud = PointCloud(points_cam_m=pts)
    a = gen.generate(cloud, rng=np.random.default_rng(5))
    b = gen.generate(cloud, rng=np.random.default_rng(5))
    assert 0 < len(a) <= 200
    np.testing.assert_array_equal(a.contacts_m, b.contacts_m)  # deterministic given the rng
    assert set(np.round(a.widths_m, 6)) <= set(np.round(np.minimum(gen.bin_vals + 0.005, 0.08).astype(np.float64), 6))
    # the network's contacts are input points (not the far ones); byogg's contact is the opened jaw, 2.5 mm out
    surface = a.contacts_m + 0.0025 * a.baselines
    d = np.min(np.linalg.norm(surface[:, None, :] - pts[None, :, :], axis=2), axis=1)
    assert d.max() < 1e-5 and (surface[:, 2] < 1.8).all()
    # scores above the fill-up threshold, the farthest-point part above the first one
    assert (a.scores > 0.19).all()


def test_selection_rules() -> None:
    rng = np.random.default_rng(1)
    pts = rng.uniform(-0.1, 0.1, (500, 3)).astype(np.float32)
    s = rng.uniform(0, 0.5, 500).astype(np.float32)
    sel = pp.select_grasps(pts, s, max_farthest_points=20, num_grasps=50, first_threshold=0.3, second_threshold=0.2)
    assert np.all(np.diff(sel) > 0) and sel.size <= 50 and (s[sel] > 0.2).all()
    above = np.flatnonzero(s > 0.3)
    fps = above[pp.farthest_points(pts[above], 20)]
    assert set(fps) <= set(sel) and fps[0] == above[0]
    rest = np.setdiff1d(sel, fps)
    others = np.setdiff1d(np.flatnonzero(s > 0.2), fps)
    assert s[rest].min() >= np.sort(s[others])[::-1][: rest.size].min()  # the highest-scoring remaining ones
    assert pp.select_grasps(pts, np.zeros(500), max_farthest_points=20, num_grasps=50).size == 0


def test_frames_and_resampling() -> None:
    p = np.array([[0.1, 0.2, 0.5], [0.3, -0.2, 0.7]], dtype=np.float32)
    x, mean = pp.to_network_frame(p)
    np.testing.assert_allclose(x + mean, p * [-1, -1, 1], atol=1e-7)
    rng = np.random.default_rng(0)
    idx = pp.regularize_count(np.zeros((10, 3)), 25, rng)
    assert idx.size == 25 and set(idx[:10]) == set(range(10))
    idx = pp.regularize_count(np.zeros((30, 3)), 25, rng)
    assert idx.size == 25 and np.unique(idx).size == 25


@pytest.mark.slow
def test_segments(gen) -> None:
    rng = np.random.default_rng(2)
    pts = _scene(rng)
    labels = np.zeros(len(pts), dtype=np.int64)
    labels[3000:4000] = 3  # the box
    cloud = PointCloud(points_cam_m=pts)
    out = gen.generate_segments(cloud, labels, rng=np.random.default_rng(0), local_regions=True, filter_grasps=True)
    assert list(out) == [3]
    box = pts[labels == 3]
    surf = out[3].contacts_m + 0.0025 * out[3].baselines
    if len(out[3]):
        d = np.min(np.linalg.norm(surf[:, None, :] - box[None, :, :], axis=2), axis=1)
        assert d.max() < 1e-4
    whole = gen.generate_segments(cloud, labels, rng=np.random.default_rng(0), local_regions=False, filter_grasps=False)
    assert list(whole) == [-1] and len(whole[-1]) > 0
    inside, seg = pp.segment_regions(pts, box)
    assert inside[labels == 3].all() and not inside[4000:].any()


def test_config_is_validated() -> None:
    with pytest.raises(ConfigError, match="max_farthest_points"):
        ContactGraspNetConfig(max_farthest_points=300, num_grasps=200)
    with pytest.raises(ConfigError, match="z_range_m"):
        ContactGraspNetConfig(z_range_m=(1.0, 0.5))
    with pytest.raises(ConfigError, match="device"):
        ContactGraspNetConfig(device="tpu")


@pytest.mark.slow
def test_byogg_run_with_contact_graspnet(analytic_seq, tmp_path) -> None:
    cfg = tmp_path / "cgn.toml"
    cfg.write_text(
        f'[pipeline.grasps]\nname = "contact_graspnet"\n\n[pipeline.grasps.params]\nweights = "{WEIGHTS}"\n'
        'num_points = 1024\ndevice = "cpu"\nz_range_m = [0.05, 1.8]\n\n[pipeline.grasps.params.architecture]\nsa_npoints = [256, 64, 32]\n'
    )
    out = tmp_path / "out"
    assert main(["run", str(analytic_seq[0]), "--grasps", "contact_graspnet", "--config", str(cfg), "--out", str(out)]) == 0
    result = json.loads((out / "result.json").read_text())
    assert result["components"]["grasps"] == "contact_graspnet"
    assert json.loads((out / "grasps.json").read_text())["grasps"]
    assert "contact_graspnet" in (out / "config.toml").read_text()


def test_byogg_run_without_weights_is_one_line(analytic_seq, tmp_path, capsys) -> None:
    out = tmp_path / "out"
    assert main(["run", str(analytic_seq[0]), "--grasps", "contact_graspnet", "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "weights file not found" in err and "NVlabs/contact_graspnet" in err
    assert not out.exists()
