"""The generator's kernels against their plain forms: the lowest box corner, the rotated neighbourhoods."""

from __future__ import annotations

import numpy as np

from byogg.geometry.se3 import so3_exp
from byogg.grasp.antipodal.collisions import boxes_clear_of_plane
from byogg.grasp.antipodal.sweep import _padded_points, _rotated
from byogg.grasp.gripper import ParallelJawGripper, gripper_boxes
from byogg.grasp.surface import SupportPlane


def _corner_heights(poses, widths, g, plane, envelope):
    """(N,) the lowest corner's height over the plane, every corner transformed (the plain form)."""
    boxes = gripper_boxes(g, widths)
    if envelope:
        hx, hy, z0, z1 = envelope
        c = g.base_to_contact_m
        env = np.broadcast_to(np.array([[-hx, -hy, c + z0], [hx, hy, c + z1]]), (boxes.shape[0], 1, 2, 3))
        boxes = np.concatenate([boxes, env], axis=1)
    out = np.full(poses.shape[0], np.inf)
    for n in range(poses.shape[0]):
        for box in boxes[n]:
            for i in range(2):
                for j in range(2):
                    for k in range(2):
                        c = np.array([box[i, 0], box[j, 1], box[k, 2]])
                        p = poses[n, :3, :3] @ c + poses[n, :3, 3]
                        out[n] = min(out[n], float(p @ plane.normal + plane.offset_m))
    return out


def test_boxes_clear_of_plane_is_the_lowest_corner() -> None:
    rng = np.random.default_rng(4)
    g = ParallelJawGripper()
    plane = SupportPlane(normal=np.array([0.0, -0.8, -0.6]), offset_m=0.5, inlier_fraction=0.5, extent_m=1.0)
    n = 200
    poses = np.tile(np.eye(4), (n, 1, 1))
    poses[:, :3, :3] = [so3_exp(rng.normal(size=3) * 2.0) for _ in range(n)]
    poses[:, :3, 3] = rng.uniform(-0.3, 0.3, (n, 3)) + [0.0, 0.0, 0.5]
    widths = rng.uniform(0.0, g.max_width_m, n)
    for envelope in ((), (0.05, 0.04, -0.2, -0.05)):
        h = _corner_heights(poses, widths, g, plane, envelope)
        clearance = float(np.median(h))
        far = np.abs(h - clearance) > 1e-9
        got = boxes_clear_of_plane(poses, widths, g, plane, clearance, envelope)
        assert 0 < got.sum() < n
        np.testing.assert_array_equal(got[far], (h >= clearance)[far])


def test_rotated_is_the_product_on_gathered_rows_value_for_value() -> None:
    rng = np.random.default_rng(5)
    pts = rng.normal(size=(300, 3))
    pts_t = _padded_points(pts)
    rows = np.vstack([pts, np.full((1, 3), 1e6)]).astype(np.float32)
    for m in (1, 2, 7, 120):
        idx = rng.integers(0, 301, size=(9, m))
        origins = rng.normal(size=(9, 3)).astype(np.float32)
        rot = rng.normal(size=(9, 6, 3)).astype(np.float32)
        plain = np.matmul(rot, (rows[idx] - origins[:, None, :]).transpose(0, 2, 1))
        got = _rotated(pts_t, idx, origins, rot)
        assert got.shape == (9, 6, m)
        assert got.tobytes() == plain.tobytes()
