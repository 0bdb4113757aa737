"""Round trips between byogg's GraspSet and the other generators' formats, and their conventions on hand-made grasps."""

from __future__ import annotations

import numpy as np
import pytest

from byogg.errors import ConfigError, ShapeError
from byogg.grasp.formats.base_pose import BaseGripper, from_base_poses, to_base_poses
from byogg.grasp.formats.cgn import from_cgn, to_cgn
from byogg.grasp.formats.graspnet import FINGER_TIP_M, from_graspnet, to_graspnet
from byogg.types import GraspSet


def _frames(rng: np.random.Generator, n: int) -> tuple[np.ndarray, np.ndarray]:
    q = rng.normal(size=(n, 3, 3))
    R = np.linalg.qr(q)[0]
    R *= np.sign(np.linalg.det(R))[:, None, None]
    return R[:, :, 0], R[:, :, 1]  # approach, baseline (orthonormal)


def _cgn_outputs(rng: np.random.Generator, n: int = 40) -> dict:
    """What the original returns: 4x4 poses built from width bins, contacts, scores, openings = bin + 5 mm."""
    a, b = _frames(rng, n)
    c = rng.uniform(-0.3, 0.3, (n, 3)) + [0, 0, 0.7]
    bins = (np.arange(10) + 0.5) * 0.008
    bins[-1] = 0.08
    w = np.minimum(bins, 0.075)[rng.integers(0, 10, n)]
    T = np.tile(np.eye(4), (n, 1, 1))
    T[:, :3, 0], T[:, :3, 1], T[:, :3, 2] = b, np.cross(a, b), a
    T[:, :3, 3] = c + 0.5 * w[:, None] * b - 0.1034 * a
    return {"poses": T, "contacts": c, "scores": rng.uniform(0.2, 0.9, n), "openings": np.minimum(w + 0.005, 0.08), "w": w}


def _grasp_set(rng: np.random.Generator, n: int = 30) -> GraspSet:
    a, b = _frames(rng, n)
    return GraspSet(contacts_m=rng.uniform(-0.2, 0.2, (n, 3)) + [0, 0, 0.6], approaches=a, baselines=b,
                    widths_m=rng.uniform(0.0, 0.08, n), scores=rng.uniform(0, 1, n))


def test_cgn_round_trip_reproduces_the_original_outputs() -> None:
    o = _cgn_outputs(np.random.default_rng(0))
    gs = from_cgn(o["poses"], o["scores"], o["contacts"])
    np.testing.assert_allclose(gs.poses(), o["poses"], atol=1e-12)
    np.testing.assert_allclose(gs.widths_m, o["openings"], atol=1e-12)
    back = to_cgn(gs)
    np.testing.assert_allclose(back["pred_grasps_cam"], o["poses"], atol=1e-12)
    np.testing.assert_allclose(back["contact_pts"], o["contacts"], atol=1e-12)
    np.testing.assert_allclose(back["scores"], o["scores"])
    # the contact sits 0.1034 m along the approach from the gripper base, on the pose's x-z plane
    rel = back["contact_pts"] - o["poses"][:, :3, 3]
    np.testing.assert_allclose(np.einsum("ij,ij->i", rel, o["poses"][:, :3, 2]), 0.1034, atol=1e-12)
    np.testing.assert_allclose(np.einsum("ij,ij->i", rel, o["poses"][:, :3, 1]), 0.0, atol=1e-12)
    np.testing.assert_allclose(np.einsum("ij,ij->i", rel, o["poses"][:, :3, 0]), -o["w"] / 2, atol=1e-12)


def test_cgn_hand_made_grasp() -> None:
    """Approach along the camera's +z, baseline +x, offset 2 cm: base 0.1034 m behind, 1 cm to the side."""
    T = np.eye(4)
    T[:3, 3] = [0.01, 0.0, 0.5 - 0.1034]
    gs = from_cgn(T[None], [0.5], [[0.0, 0.0, 0.5]])
    assert gs.widths_m[0] == pytest.approx(0.025)
    np.testing.assert_allclose(gs.contacts_m[0], [-0.0025, 0.0, 0.5], atol=1e-12)  # the opened jaw's inner face
    np.testing.assert_allclose(gs.approaches[0], [0, 0, 1])
    np.testing.assert_allclose(gs.baselines[0], [1, 0, 0])


def test_graspnet_round_trips() -> None:
    rng = np.random.default_rng(1)
    gs = _grasp_set(rng)
    depth = rng.uniform(0.01, 0.04, len(gs))
    rows = to_graspnet(gs, depth_m=depth, height_m=0.02, object_id=7)
    assert rows.shape == (len(gs), 17) and (rows[:, 16] == 7).all() and (rows[:, 2] == 0.02).all()
    again = from_graspnet(rows)
    for k in ("contacts_m", "approaches", "baselines", "widths_m", "scores"):
        np.testing.assert_allclose(getattr(again, k), getattr(gs, k), atol=1e-12)
    np.testing.assert_allclose(to_graspnet(again, depth_m=depth, height_m=0.02, object_id=7), rows, atol=1e-12)


def test_graspnet_hand_made_grasp_keeps_the_fingertips() -> None:
    """Approach +z (GraspNet x), closing +x (GraspNet y), grasp point at 0.5 m, depth 3 cm: tips at 0.53 m."""
    R = np.array([[0.0, 1, 0], [0, 0, 1], [1, 0, 0]])  # columns: x = approach (cam z), y = closing (cam x)
    row = np.concatenate([[0.8, 0.04, 0.02, 0.03], R.reshape(-1), [0.0, 0.0, 0.5], [3]])
    gs = from_graspnet(row)
    np.testing.assert_allclose(gs.approaches[0], [0, 0, 1], atol=1e-12)
    np.testing.assert_allclose(gs.baselines[0], [1, 0, 0], atol=1e-12)
    base = gs.poses()[0, :3, 3]
    np.testing.assert_allclose(base + FINGER_TIP_M * gs.approaches[0], [0, 0, 0.53], atol=1e-12)
    np.testing.assert_allclose(gs.contacts_m[0], [-0.02, 0.0, 0.53 - FINGER_TIP_M + 0.1034], atol=1e-12)


def test_graspnet_rejects_bad_rows_and_drops_wide_grasps() -> None:
    with pytest.raises(ShapeError, match="17"):
        from_graspnet(np.zeros((3, 16)))
    rows = to_graspnet(_grasp_set(np.random.default_rng(2), 5))
    rows[2, 1] = 0.1  # wider than the Panda opens
    assert len(from_graspnet(rows)) == 4


def test_base_pose_panda_is_the_cgn_pose() -> None:
    o = _cgn_outputs(np.random.default_rng(3))
    gs = from_base_poses(o["poses"], o["scores"], o["w"])
    np.testing.assert_allclose(gs.poses(), o["poses"], atol=1e-12)
    T, s, w = to_base_poses(gs)
    np.testing.assert_allclose(T, o["poses"], atol=1e-12)


def test_base_pose_other_gripper_round_trips() -> None:
    """A gripper approaching along its -y, closing along z, contact line 0.15 m out, opening 0.14 m."""
    g = BaseGripper(approach_axis="-y", closing_axis="z", base_to_contact_m=0.15, max_width_m=0.14)
    rng = np.random.default_rng(4)
    a, b = _frames(rng, 20)
    T = np.tile(np.eye(4), (20, 1, 1))
    T[:, :3, 1], T[:, :3, 2] = -a, b
    T[:, :3, 0] = np.cross(T[:, :3, 1], T[:, :3, 2])
    T[:, :3, 3] = rng.uniform(-0.2, 0.2, (20, 3))
    w = rng.uniform(0.0, 0.14, 20)
    gs = from_base_poses(T, rng.uniform(0, 1, 20), w, gripper=g)
    np.testing.assert_allclose(gs.approaches, a, atol=1e-12)
    np.testing.assert_allclose(gs.contacts_m + 0.5 * w[:, None] * gs.baselines, T[:, :3, 3] + 0.15 * a, atol=1e-12)
    back, _, w2 = to_base_poses(gs, gripper=g)
    np.testing.assert_allclose(back, T, atol=1e-12)
    np.testing.assert_allclose(w2, w)
    full = from_base_poses(T, np.ones(20), gripper=g)  # no widths: the gripper opens fully
    assert (full.widths_m == 0.14).all()


def test_base_gripper_is_validated() -> None:
    with pytest.raises(ConfigError, match="different axes"):
        BaseGripper(approach_axis="z", closing_axis="-z")
    with pytest.raises(ConfigError, match="approach_axis"):
        BaseGripper(approach_axis="w")
