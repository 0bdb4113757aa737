"""The ``file`` generator: grasps another program wrote, one file per reference frame, in every format."""

from __future__ import annotations

import numpy as np
import pytest

from byogg.errors import ConfigError, InputError
from byogg.grasp.formats.base_pose import to_base_poses
from byogg.grasp.formats.cgn import to_cgn
from byogg.grasp.formats.file_generator import (
    FileGraspGenerator,
    FileGraspsConfig,
    read_grasps_file,
    save_grasps,
)
from byogg.grasp.formats.graspnet import to_graspnet
from byogg.types import GraspSet, PointCloud

CLOUD = PointCloud(points_cam_m=np.zeros((0, 3), dtype=np.float32))
RNG = np.random.default_rng(0)


def _grasps(seed: int, n: int = 12) -> GraspSet:
    rng = np.random.default_rng(seed)
    R = np.linalg.qr(rng.normal(size=(n, 3, 3)))[0]
    return GraspSet(contacts_m=rng.uniform(-0.2, 0.2, (n, 3)) + [0, 0, 0.6], approaches=R[:, :, 0], baselines=R[:, :, 1],
                    widths_m=rng.uniform(0.01, 0.075, n), scores=rng.uniform(0, 1, n))


def _same(a: GraspSet, b: GraspSet) -> None:
    for k in ("contacts_m", "approaches", "baselines", "widths_m", "scores"):
        np.testing.assert_allclose(getattr(a, k), getattr(b, k), atol=1e-10)


def test_every_format_reads_back(tmp_path) -> None:
    g = [_grasps(i) for i in range(4)]
    save_grasps(tmp_path / "000_byogg.npz", g[0])
    c = to_cgn(g[1])
    np.savez(tmp_path / "001_cgn.npz", pred_grasps_cam=c["pred_grasps_cam"], scores=c["scores"], contact_pts=c["contact_pts"])
    np.save(tmp_path / "002_graspnet.npy", to_graspnet(g[2], depth_m=0.02))
    T, s, w = to_base_poses(g[3])
    np.savez(tmp_path / "003_pose.npz", poses=T, scores=s, widths_m=w)
    gen = FileGraspGenerator(FileGraspsConfig(path=str(tmp_path)))
    for k in range(4):
        _same(gen.generate(CLOUD, rng=RNG), g[k])
    with pytest.raises(InputError, match="reference frame 5"):
        gen.generate(CLOUD, rng=RNG)
    gen.reset()
    _same(gen.generate(CLOUD, rng=RNG), g[0])
    cyc = FileGraspGenerator(FileGraspsConfig(path=str(tmp_path), pattern="*.npy", cycle=True))
    _same(cyc.generate(CLOUD, rng=RNG), g[2])
    _same(cyc.generate(CLOUD, rng=RNG), g[2])


def test_contact_graspnet_segment_dicts_need_allow_pickle(tmp_path) -> None:
    """inference.py saves {segment id: array} dicts (pickled object arrays)."""
    a, b = to_cgn(_grasps(5, 7)), to_cgn(_grasps(6, 4))
    f = tmp_path / "predictions_1.npz"
    np.savez(f, **{k: {1.0: a[k], 2.0: b[k]} for k in ("pred_grasps_cam", "scores", "contact_pts")})
    with pytest.raises(InputError, match="allow_pickle"):
        read_grasps_file(f)
    both = read_grasps_file(f, FileGraspsConfig(allow_pickle=True))
    assert len(both) == 11
    two = read_grasps_file(f, FileGraspsConfig(allow_pickle=True, segment=2))
    _same(two, _grasps(6, 4))
    with pytest.raises(InputError, match="no segment 3"):
        read_grasps_file(f, FileGraspsConfig(allow_pickle=True, segment=3))


def test_bad_files_and_configs(tmp_path) -> None:
    np.savez(tmp_path / "x.npz", foo=np.zeros(3))
    with pytest.raises(InputError, match="unknown grasps layout"):
        read_grasps_file(tmp_path / "x.npz")
    (tmp_path / "y.npz").write_text("not numpy")
    with pytest.raises(InputError, match="cannot be read"):
        read_grasps_file(tmp_path / "y.npz")
    with pytest.raises(ConfigError, match="no such file"):
        FileGraspGenerator(FileGraspsConfig(path=str(tmp_path / "missing")))
    with pytest.raises(ConfigError, match="format"):
        FileGraspsConfig(format="yaml")


def test_the_committed_example_file_reads() -> None:
    """tests/fixtures/cgn_file_grasps.npz: five grasps in the byogg format (also the registry contract's example)."""
    from pathlib import Path

    from byogg.grasp.base import GRASP

    f = Path(__file__).resolve().parents[2] / "fixtures" / "cgn_file_grasps.npz"
    g = GRASP.create("file", path=str(f)).generate(CLOUD, rng=RNG)
    assert len(g) == 5 and g.scores.tolist() == [0.9, 0.8, 0.7, 0.6, 0.5]
