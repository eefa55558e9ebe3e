import numpy as np
import pytest

from tkc.errors import ConfigError
from tkc.types import Pose2D
from tkc_classic.solvers import RansacSolver, RigidSolver, TwoPointSolver


def test_ransac_ignores_an_outlier_that_bends_least_squares():
    rng = np.random.default_rng(0)
    g = rng.uniform(-7, 7, (6, 2))
    t = Pose2D(1.0, -0.5, 4.0)
    c = t.apply(g)
    c[2] += [5.0, 0.0]  # the paper's failure: one keypoint matched to the wrong corner
    res = RansacSolver(inlier_mm=0.3).solve(g, c, np.ones(6))
    pose, rms = res.pose, res.rms
    assert abs(pose.x_mm - 1.0) < 1e-6 and abs(pose.theta_deg - 4.0) < 1e-6 and rms < 1e-6
    assert res.inliers.tolist() == [True, True, False, True, True, True]  # the outlier is named
    bad = RigidSolver().solve(g, c, np.ones(6)).pose
    assert abs(bad.x_mm - 1.0) > 0.3


def test_ransac_without_consensus_is_infinite_residual():
    g = np.array([[0.0, 0.0], [5.0, 0.0], [0.0, 5.0]])
    c = np.array([[0.0, 0.0], [-5.0, 3.0], [9.0, 9.0]])
    rms = RansacSolver(inlier_mm=0.2, min_inliers=3).solve(g, c, np.ones(3)).rms
    assert rms == float("inf")


def test_two_point_refuses_other_k():
    with pytest.raises(ConfigError, match="exactly 2"):
        TwoPointSolver().solve(np.zeros((3, 2)), np.zeros((3, 2)), np.ones(3))


def test_rotation_prior_beats_a_periodic_wrong_consensus():
    # four teeth on a rim of radius 20 mm about (0, 30); the object moved by (0.5, 0, 1 deg) but
    # four of the seven matches landed one 18 deg pitch further round the gear: without a prior
    # that rotated consensus wins; with max_rotation_deg it cannot, and the truth (3 points) wins
    centre = np.array([0.0, 30.0])
    ang = np.radians([-100, -95, -90, -85, -80, -70, -60])
    g = centre + 20 * np.stack([np.cos(ang), np.sin(ang)], 1)
    truth = Pose2D(0.5, 0.0, 1.0)
    c = truth.apply(g)
    pitch = Pose2D(*(centre - Pose2D(0, 0, 18.0).apply(centre[None])[0]), 18.0)  # rotate 18 deg about centre
    c[:4] = pitch.apply(c[:4])
    wrong = RansacSolver(inlier_mm=0.3, max_rotation_deg=None).solve(g, c, np.ones(7)).pose
    assert abs(wrong.theta_deg - 19.0) < 1e-6
    res = RansacSolver(inlier_mm=0.3, max_rotation_deg=10).solve(g, c, np.ones(7))
    pose, rms = res.pose, res.rms
    assert res.inliers.tolist() == [False] * 4 + [True] * 3
    assert abs(pose.theta_deg - 1.0) < 1e-6 and abs(pose.x_mm - 0.5) < 1e-6 and rms < 1e-6


def test_rotation_prior_with_only_wide_hypotheses_is_infinite_residual():
    g = np.array([[0.0, 0.0], [5.0, 0.0], [0.0, 5.0]])
    c = Pose2D(0.0, 0.0, 30.0).apply(g)
    rms = RansacSolver(max_rotation_deg=10).solve(g, c, np.ones(3)).rms
    assert rms == float("inf")
    with pytest.raises(ConfigError, match="max_rotation_deg must be > 0"):
        RansacSolver(max_rotation_deg=0)


def _exhaustive(solver: RansacSolver, g: np.ndarray, c: np.ndarray, w: np.ndarray) -> np.ndarray | None:
    """The inliers of the best pair scored one pair at a time (the loop before the vectorised leaders)."""
    from tkc.geometry import fit_rigid

    best, best_key = None, (-1, -np.inf)
    for i in range(len(g)):
        for j in range(i + 1, len(g)):
            if np.hypot(*(g[i] - g[j])) < 1e-6:
                continue
            pose, _ = fit_rigid(g[[i, j]], c[[i, j]])
            if solver.max_rotation_deg is not None and abs(pose.theta_deg) > solver.max_rotation_deg:
                continue
            err = np.hypot(*(c - pose.apply(g)).T)
            inl = err < solver.inlier_mm
            key = (int(inl.sum()), float(w[inl].sum() - err[inl].sum()))
            if key > best_key:
                best, best_key = inl, key
    return best


@pytest.mark.parametrize("seed", range(2))
def test_ransac_picks_the_pair_that_scoring_every_pair_exactly_picks(seed):
    rng = np.random.default_rng(seed)
    for trial in range(40):
        k = int(rng.integers(2, 19))
        g = rng.uniform(-10, 10, (k, 2))
        if trial % 5 == 0:
            g = np.round(g)  # a lattice: tied keys
        th = np.radians(rng.uniform(-15, 15))
        c = g @ np.array([[np.cos(th), -np.sin(th)], [np.sin(th), np.cos(th)]]).T + rng.uniform(-5, 5, 2)
        c = c + rng.normal(0, rng.choice([0.01, 0.2, 0.5]), (k, 2))
        out = rng.random(k) < 0.3
        c[out] = rng.uniform(-10, 10, (int(out.sum()), 2))  # wrong matches
        if trial % 7 == 0:
            c[1] = c[0]  # two keypoints matched to one place (a zero cross-covariance)
        w = rng.uniform(0.5, 1.0, k)
        for solver in (RansacSolver(), RansacSolver(weighted=False), RansacSolver(max_rotation_deg=None)):
            ww = w if solver.weighted else np.ones(k)
            want = _exhaustive(solver, g, c, ww)
            got = solver.solve(g, c, w).inliers
            assert (want is None and got is None) or np.array_equal(want, got)


@pytest.mark.parametrize("solver", [TwoPointSolver(), RigidSolver(), RansacSolver()], ids=lambda s: type(s).__name__)
def test_every_solver_returns_a_solver_result(solver):
    from tkc.types import SolverResult

    g = np.array([[0.0, 0.0], [5.0, 0.0]])
    res = solver.solve(g, Pose2D(0.3, 0.1, 2.0).apply(g), np.ones(2))
    assert isinstance(res, SolverResult) and abs(res.pose.theta_deg - 2.0) < 1e-9 and res.rms < 1e-9
    assert not hasattr(solver, "last_inliers")  # no side channel
