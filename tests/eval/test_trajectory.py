import numpy as np
import pytest

from byogg.errors import InputError
from byogg.eval.trajectory import align, ape_errors, ate, rpe, rpe_errors, rpe_pairs, umeyama
from byogg.geometry.se3 import se3_exp


def traj(rng, n=30):
    return np.stack([se3_exp(np.concatenate([rng.normal(size=3) * 0.2, rng.normal(size=3) * 0.3])) for _ in range(n)])


def test_ate_hand_computed():
    gt = np.tile(np.eye(4), (3, 1, 1))
    est = gt.copy()
    est[:, 0, 3] = [0.0, 0.03, 0.04]
    e = ate(est, gt)
    assert e.rmse == pytest.approx(np.sqrt((0.03**2 + 0.04**2) / 3)) and e.max == pytest.approx(0.04)


def test_metrics_invariant_under_rigid_transform_of_both():
    rng = np.random.default_rng(0)
    gt = traj(rng)
    est = np.einsum("nij,njk->nik", gt, np.stack([se3_exp(rng.normal(size=6) * 0.01) for _ in gt]))
    T = se3_exp(rng.normal(size=6))
    gt2, est2 = np.einsum("ij,njk->nik", T, gt), np.einsum("ij,njk->nik", T, est)
    assert ate(est, gt).rmse == pytest.approx(ate(est2, gt2).rmse, rel=1e-9)
    t1, r1 = rpe(est, gt)
    t2, r2 = rpe(est2, gt2)
    assert t1.rmse == pytest.approx(t2.rmse, rel=1e-9) and r1.rmse == pytest.approx(r2.rmse, rel=1e-9)


def test_alignment_recovers_sim3():
    rng = np.random.default_rng(1)
    p = rng.normal(size=(50, 3))
    T = se3_exp(rng.normal(size=6))
    q = 2.5 * p @ T[:3, :3].T + T[:3, 3]
    A, s = umeyama(p, q, with_scale=True)
    assert s == pytest.approx(2.5)
    np.testing.assert_allclose(A, T, atol=1e-9)
    est = np.tile(np.eye(4), (50, 1, 1))
    est[:, :3, 3] = p
    gt = np.tile(np.eye(4), (50, 1, 1))
    gt[:, :3, 3] = q
    assert ate(est, gt, align="sim3").rmse < 1e-9
    assert ate(est, gt).rmse > 0.1


# --- against brute-force versions written from the definitions (loops, np.linalg.inv, arccos) -------------


def _noisy(rng, gt, sigma_t=0.01, sigma_r=0.01, drift=0.0):
    out = []
    for k, T in enumerate(gt):
        E = se3_exp(np.concatenate([rng.normal(size=3) * sigma_t + drift * k, rng.normal(size=3) * sigma_r]))
        out.append(T @ E)
    return np.stack(out)


def _brute_rpe(P, Q, pairs):
    et, er = [], []
    for i, j in pairs:
        E = np.linalg.inv(np.linalg.inv(Q[i]) @ Q[j]) @ (np.linalg.inv(P[i]) @ P[j])
        et.append(np.sqrt(np.sum(E[:3, 3] ** 2)))
        er.append(np.arccos(np.clip((np.trace(E[:3, :3]) - 1) / 2, -1, 1)))
    return np.array(et), np.array(er)


def _brute_sim3_rmse(P, Q):
    """ATE after the best similarity, found by a generic optimiser over (log s, rotvec, t)."""
    from scipy.optimize import least_squares
    from scipy.spatial.transform import Rotation

    p, q = P[:, :3, 3], Q[:, :3, 3]

    def res(x):
        return (np.exp(x[0]) * Rotation.from_rotvec(x[1:4]).apply(p) + x[4:] - q).ravel()

    x = least_squares(res, np.zeros(7), xtol=1e-15, ftol=1e-15, gtol=1e-15).x
    return np.sqrt(np.mean(np.sum(res(x).reshape(-1, 3) ** 2, axis=1))), np.exp(x[0])


def test_rpe_matches_brute_force_for_every_pair_rule():
    rng = np.random.default_rng(3)
    gt = [np.eye(4)]
    for _ in range(59):
        gt.append(gt[-1] @ se3_exp(np.concatenate([rng.normal(size=3) * 0.05 + [0, 0, 0.05], rng.normal(size=3) * 0.05])))
    gt = np.stack(gt)
    est = _noisy(rng, gt, drift=1e-3)
    for delta, unit, all_pairs, want in ((1, "frames", False, [(i, i + 1) for i in range(59)]),
                                         (7, "frames", False, [(i, i + 7) for i in range(0, 53, 7)]),
                                         (7, "frames", True, [(i, i + 7) for i in range(53)])):
        pairs = rpe_pairs(est, delta, unit, all_pairs=all_pairs)
        assert pairs == want
        t_ref, r_ref = _brute_rpe(est, gt, pairs)
        t, r = rpe_errors(est, gt, pairs)
        np.testing.assert_allclose(t, t_ref, rtol=0, atol=1e-12)
        np.testing.assert_allclose(r, r_ref, rtol=0, atol=1e-7)  # arccos loses digits near 0


def test_path_pairs_hand_computed():
    # a straight path with steps of 0.25 m: the path since the last pair pose reaches 1.0 m at poses 4, 8, 12
    # (evo's consecutive pairs start there, not at pose 0)
    T = np.tile(np.eye(4), (14, 1, 1))
    T[:, 0, 3] = 0.25 * np.arange(14)
    assert rpe_pairs(T, 1.0, "m", all_pairs=False) == [(4, 8), (8, 12)]
    assert rpe_pairs(T, 1.0, "m", all_pairs=True) == [(i, i + 4) for i in range(10)]
    # 1.1 m: the nearest path length is 1.0 (not 1.25), 0.1 off: inside 10 % of 1.1, outside 5 %
    assert rpe_pairs(T, 1.1, "m", all_pairs=True) == [(i, i + 4) for i in range(10)]
    assert rpe_pairs(T, 1.1, "m", all_pairs=True, rel_tol=0.05) == []


def test_time_pairs_skip_missing_frames_and_the_end():
    t = np.arange(10) * 0.5
    t = np.delete(t, [6])  # frame at 3.0 s lost
    T = np.tile(np.eye(4), (len(t), 1, 1))
    pairs = rpe_pairs(T, 1.0, "s", timestamps_s=t)
    got = [(t[i], t[j]) for i, j in pairs]
    # 2.0 s -> 3.0 s is gone (3.0 lost); near the end no pose is 1 s later
    assert got == [(0.0, 1.0), (0.5, 1.5), (1.0, 2.0), (1.5, 2.5), (2.5, 3.5), (3.5, 4.5)]
    with pytest.raises(InputError, match="timestamp"):
        rpe_pairs(T, 1.0, "s")


def test_alignments_match_a_generic_optimiser():
    rng = np.random.default_rng(4)
    gt = traj(rng, 40)
    est = _noisy(rng, gt, sigma_t=0.02)
    A = se3_exp(rng.normal(size=6))
    est[:, :3, :3] = A[:3, :3] @ est[:, :3, :3]
    est[:, :3, 3] = 0.7 * est[:, :3, 3] @ A[:3, :3].T + A[:3, 3]
    rmse, s = _brute_sim3_rmse(est, gt)
    assert ate(est, gt, align="sim3").rmse == pytest.approx(rmse, abs=1e-9)
    aligned, s_ours = align(est, gt, "sim3")
    assert s_ours == pytest.approx(s, rel=1e-7)
    # SE(3): the optimiser with the scale held at 1
    from scipy.optimize import least_squares
    from scipy.spatial.transform import Rotation

    p, q = est[:, :3, 3], gt[:, :3, 3]
    x = least_squares(lambda x: (Rotation.from_rotvec(x[:3]).apply(p) + x[3:] - q).ravel(), np.zeros(6),
                      xtol=1e-15, ftol=1e-15, gtol=1e-15).x
    e = np.linalg.norm(Rotation.from_rotvec(x[:3]).apply(p) + x[3:] - q, axis=1)
    assert ate(est, gt, align="se3").rmse == pytest.approx(np.sqrt(np.mean(e**2)), abs=1e-9)
    # the aligned orientations are rotated too (RPE is unchanged by an SE(3) alignment)
    a3, _ = align(est, gt, "se3")
    t1, r1 = rpe(est, gt, 3)
    t2, r2 = rpe(a3, gt, 3)
    assert t1.rmse == pytest.approx(t2.rmse, rel=1e-9) and r1.rmse == pytest.approx(r2.rmse, rel=1e-9)


def test_alignment_needs_three_poses_and_a_known_mode():
    gt = np.tile(np.eye(4), (2, 1, 1))
    assert ate(gt, gt, align="se3").n == 0
    with pytest.raises(InputError, match="expected one of"):
        ate(np.tile(np.eye(4), (4, 1, 1)), np.tile(np.eye(4), (4, 1, 1)), align="affine")


def test_against_evo_itself():
    """evo (the eval extra) on random trajectories: APE none/SE(3)/Sim(3), RPE in frames and all-pairs metres."""
    evo_metrics = pytest.importorskip("evo.core.metrics")
    from evo.core.trajectory import PosePath3D

    rng = np.random.default_rng(5)
    gt = traj(rng, 50)
    est = _noisy(rng, gt, sigma_t=0.03, drift=2e-3)
    for mode, (al, sc) in {"none": (False, False), "se3": (True, False), "sim3": (True, True)}.items():
        ref, e = PosePath3D(poses_se3=list(gt)), PosePath3D(poses_se3=list(est))
        if al:
            e.align(ref, correct_scale=sc)
        m = evo_metrics.APE(evo_metrics.PoseRelation.translation_part)
        m.process_data((ref, e))
        np.testing.assert_allclose(ape_errors(est, gt, mode), m.error, rtol=0, atol=1e-9)
    ref, e = PosePath3D(poses_se3=list(gt)), PosePath3D(poses_se3=list(est))
    for delta, unit, evo_unit, all_pairs in ((4, "frames", evo_metrics.Unit.frames, False),
                                             (4, "frames", evo_metrics.Unit.frames, True),
                                             (1.0, "m", evo_metrics.Unit.meters, True)):
        t, r = rpe_errors(est, gt, rpe_pairs(est, delta, unit, all_pairs=all_pairs))
        for rel, ours in ((evo_metrics.PoseRelation.translation_part, t), (evo_metrics.PoseRelation.rotation_angle_rad, r)):
            m = evo_metrics.RPE(rel, delta=delta, delta_unit=evo_unit, all_pairs=all_pairs)
            m.process_data((ref, e))
            np.testing.assert_allclose(ours, m.error, rtol=0, atol=1e-9)
