"""tkc.alignment's vector fields (the gel's slopes): a warp moves them and turns their components,
in the search, the refinement, the scores and the information matrix; plain fields are unchanged."""
from __future__ import annotations

import math

import numpy as np
import pytest

from tkc import alignment as al
from tkc.contact import ContactEstimator
from tkc.geometry import SensorCalibration

H, W = 96, 128
CTR = ((W - 1) / 2.0, (H - 1) / 2.0)
PAIRS = ((0, 1),)


def _bumps(seed: int, n: int = 18):
    rng = np.random.default_rng(seed)
    return [(rng.uniform(10, W - 10), rng.uniform(10, H - 10), rng.uniform(4, 9), rng.uniform(0.5, 1.5)) for _ in range(n)]


def _slopes(bumps, warp=None) -> np.ndarray:
    """Exact slopes ``[H, W, 2]`` (per px) of Gaussian bumps, moved by the ``2x3`` pixel ``warp`` (the
    part's motion: the bump at ``p`` lies at ``warp p``)."""
    v, u = np.mgrid[0:H, 0:W].astype(np.float64)
    gx, gy = np.zeros((H, W)), np.zeros((H, W))
    for cu, cv, s, a in bumps:
        if warp is not None:
            cu, cv = warp[:, :2] @ (cu, cv) + warp[:, 2]
        e = a * np.exp(-((u - cu) ** 2 + (v - cv) ** 2) / (2 * s * s))
        gx -= e * (u - cu) / (s * s)
        gy -= e * (v - cv) / (s * s)
    return np.stack([gx, gy], -1).astype(np.float32)


@pytest.mark.parametrize("theta", [5.0, -5.0])
def test_a_slope_field_turned_by_five_degrees_is_registered_to_a_hundredth_of_a_degree(theta):
    truth = al.rotation_warp(theta, CTR, (2.0, -1.5))
    goal, cur = al.VectorField(_slopes(_bumps(0)), PAIRS), al.VectorField(_slopes(_bumps(0), truth), PAIRS)
    w = al.refine_scaled(goal, cur, al.rotation_warp(0.0, CTR), 1)
    assert w is not None
    assert abs(al.warp_angle_deg(w) - theta) < 0.01
    assert np.abs(w[:, 2] - truth[:, 2]).max() < 0.05  # px
    assert al.score(goal, cur, w).ncc > 0.999
    scalars = al.refine_scaled(np.asarray(goal), np.asarray(cur), al.rotation_warp(0.0, CTR), 1)
    assert abs(al.warp_angle_deg(scalars) - theta) > 0.1  # unturned components pull the rotation toward 0


def test_warping_a_vector_field_turns_its_components_back_into_the_goals_axes():
    truth = al.rotation_warp(8.0, CTR, (1.0, 2.0))
    g, c = _slopes(_bumps(1)), _slopes(_bumps(1), truth)
    as_vectors = al.score(al.VectorField(g, PAIRS), al.VectorField(c, PAIRS), truth)
    as_scalars = al.score(g, c, truth)  # the components compared unturned: the residual of cos/sin 8 deg
    assert as_vectors.ncc > 0.999 and as_vectors.ncc > as_scalars.ncc
    assert as_vectors.residual < 0.3 * as_scalars.residual


def test_the_global_search_turns_the_goals_vectors_with_the_goal():
    truth = al.rotation_warp(6.0, CTR, (8.0, -4.0))
    g, c = al.VectorField(_slopes(_bumps(2)), PAIRS), al.VectorField(_slopes(_bumps(2), truth), PAIRS)
    vol = al.search(al.shrink(g, 2), al.shrink(c, 2), CTR, 2, np.arange(-5, 6) * 2.0, 20.0)
    assert vol.thetas_deg[vol.best[0]] == 6.0
    plain = al.search(al.shrink(np.asarray(g), 2), al.shrink(np.asarray(c), 2), CTR, 2, np.arange(-5, 6) * 2.0, 20.0)
    assert vol.best_score > plain.best_score  # the turned components match


def test_a_round_bump_leaves_the_rotation_unconstrained_only_when_its_slopes_are_vectors():
    g = _slopes([(CTR[0], CTR[1], 14.0, 1.0)])
    scalar = al.information(g, CTR, scale=1)
    vector = al.information(al.VectorField(g, PAIRS), CTR, scale=1)
    assert vector[2, 2] < 1e-3 * scalar[2, 2]  # turning a round bump changes nothing
    np.testing.assert_allclose(vector[:2, :2], scalar[:2, :2])  # translations are as constrained


def test_the_pairs_survive_shrinking_slicing_and_arithmetic_but_not_a_sum_over_channels():
    f = al.VectorField(np.zeros((H, W, 3), np.float32), PAIRS)
    assert al.vector_pairs(al.shrink(f, 4)) == PAIRS and al.vector_pairs(f * 2 + 1) == PAIRS
    assert al.vector_pairs((f * f).sum(2)) == () and al.vector_pairs(np.zeros((H, W, 3))) == ()
    assert al.as_vectors(np.ones((H, W, 3), np.float32), f).pairs == PAIRS


def _field(image, background):
    """The test's field: the 'image' is the slope field itself (as the shape descriptor's)."""
    return image


def test_a_smooth_goal_verifies_its_own_pose_turned_and_refuses_another_part():
    calib = SensorCalibration(mm_per_px=(0.1, 0.1), center_px=CTR, image_size=(H, W))
    est = ContactEstimator(calib, field=_field, max_shift_mm=3.0, max_rotation_deg=8.0)
    goal = al.VectorField(_slopes(_bumps(3, 30)), PAIRS)
    est.set_goal(goal, None)
    truth = al.rotation_warp(4.0, CTR, (6.0, -5.0))
    res = est.estimate(al.VectorField(_slopes(_bumps(3, 30), truth), PAIRS))
    assert res.verified and not res.ambiguous
    assert abs(res.best.pose.theta_deg - al.warp_to_pose(truth, calib).theta_deg) < 0.3
    other = est.estimate(al.VectorField(_slopes(_bumps(4, 30)), PAIRS))
    assert not other.verified and other.reason
