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
    pose, rms = RansacSolver(inlier_mm=0.3).solve(g, c, np.ones(6))
    assert abs(pose.x_mm - 1.0) < 1e-6 and abs(pose.theta_deg - 4.0) < 1e-6 and rms < 1e-6
    bad, _ = RigidSolver().solve(g, c, np.ones(6))
    assert abs(bad.x_mm - 1.0) > 0.3


def test_ransac_without_consensus_is_infinite_residual():
    g = np.array([[0.0, 0.0], [5.0, 0.0], [0.0, 5.0]])
    c = np.array([[0.0, 0.0], [-5.0, 3.0], [9.0, 9.0]])
    _, rms = RansacSolver(inlier_mm=0.2, min_inliers=3).solve(g, c, np.ones(3))
    assert rms == float("inf")


def test_two_point_refuses_other_k():
    with pytest.raises(ConfigError, match="exactly 2"):
        TwoPointSolver().solve(np.zeros((3, 2)), np.zeros((3, 2)), np.ones(3))
