"""tkc.alignment on synthetic contact images with a known warp: the global search, the
sub-pixel refinement, fair comparison of poses, and the information matrix."""
from __future__ import annotations

import math

import cv2
import numpy as np
import pytest

from tkc import alignment as al
from tkc.geometry import SensorCalibration
from tkc.types import Pose2D

H, W = 240, 320
CENTER = (159.5, 119.5)


def texture(seed: int = 0) -> np.ndarray:
    """A random blob texture ``[H, W, 3]`` (band-passed, like a contact image)."""
    rng = np.random.default_rng(seed)
    x = rng.normal(size=(H, W, 3)).astype(np.float32)
    return cv2.GaussianBlur(x, (0, 0), 3.0) - cv2.GaussianBlur(x, (0, 0), 12.0)


def moved(img: np.ndarray, warp: np.ndarray) -> np.ndarray:
    """The current image of a goal ``img`` whose content moved by ``warp``: current(W x) = goal(x)."""
    return cv2.warpAffine(img, warp, (W, H), flags=cv2.INTER_LINEAR, borderValue=0)


def test_rotation_warp_turns_about_the_centre():
    w = al.rotation_warp(90.0, CENTER)
    assert np.allclose(w @ [*CENTER, 1.0], CENTER)
    assert np.allclose(w @ [CENTER[0] + 10, CENTER[1], 1.0], [CENTER[0], CENTER[1] + 10])


def test_warp_pose_round_trip_and_units():
    cal = SensorCalibration()
    p = Pose2D(1.2, -0.7, 3.0)
    w = al.pose_to_warp(p, cal)
    q = al.warp_to_pose(w, cal)
    assert abs(q.x_mm - p.x_mm) < 1e-9 and abs(q.z_mm - p.z_mm) < 1e-9 and abs(q.theta_deg - p.theta_deg) < 1e-9
    # a pure shift of 10 px to the right is +10 * 0.0634 mm in x; image down is -z
    q = al.warp_to_pose(al.rotation_warp(0.0, CENTER, (10.0, 5.0)), cal)
    assert q.x_mm == pytest.approx(0.634) and q.z_mm == pytest.approx(-0.317) and q.theta_deg == pytest.approx(0.0)


@pytest.mark.parametrize("theta, shift", [(4.0, (23.0, -11.0)), (-7.0, (-40.0, 18.0)), (0.0, (6.0, 31.0))])
def test_search_then_refine_recovers_a_known_rotation_and_shift(theta, shift):
    g = texture(1)
    truth = al.rotation_warp(theta, CENTER, shift)
    c = moved(g, truth)
    vol = al.search(al.shrink(g, 8), al.shrink(c, 8), CENTER, 8, np.arange(-10, 10.1, 2.0), 60)
    coarse = vol.warp()
    assert abs(al.warp_angle_deg(coarse) - theta) <= 1.01 + 1e-6
    fine = al.refine(g, c, coarse, scale=2)
    assert fine is not None
    pts = np.array([[40.0, 40.0, 1.0], [280.0, 200.0, 1.0]])
    err = np.abs(pts @ fine.T - pts @ truth.T).max()
    assert err < 0.1  # px, from a start up to 4 px and 1 deg off
    assert al.score(g, c, fine).ncc > al.score(g, c, coarse).ncc


def test_a_search_plan_made_once_gives_the_same_volume_for_every_image():
    g = al.shrink(texture(4), 8)
    thetas = np.arange(-6, 6.1, 2.0)
    plan = al.plan_search(g, CENTER, 8, thetas, 48)
    for shift in ((16.0, -8.0), (-24.0, 8.0)):
        c = al.shrink(moved(texture(4), al.rotation_warp(2.0, CENTER, shift)), 8)
        direct = al.search(g, c, CENTER, 8, thetas, 48).scores
        planned = plan.search(c).scores
        assert np.array_equal(np.isfinite(direct), np.isfinite(planned))
        assert np.allclose(direct[np.isfinite(direct)], planned[np.isfinite(planned)], atol=1e-9)
    with pytest.raises(ValueError, match="search plan"):
        plan.search(al.shrink(texture(4), 4))


def _lattice(pitch: int = 64, radius: int = 18) -> np.ndarray:
    """Rings of a square lattice of round studs ``[H, W, 1]`` (band-passed like a contact image)."""
    img = np.zeros((H, W), np.float32)
    for v in range(-pitch, H + pitch, pitch):
        for u in range(-pitch, W + pitch, pitch):
            cv2.circle(img, (u + 20, v + 30), radius, 1.0, -1)
    return (cv2.GaussianBlur(img, (0, 0), 1.5) - cv2.GaussianBlur(img, (0, 0), 12.0))[..., None]


def _edge() -> np.ndarray:
    """One straight horizontal edge across the whole image ``[H, W, 1]``."""
    img = np.zeros((H, W), np.float32)
    img[H // 2:] = 1.0
    return (cv2.GaussianBlur(img, (0, 0), 1.5) - cv2.GaussianBlur(img, (0, 0), 12.0))[..., None]


def test_repeats_are_a_lattice_s_periods_and_nothing_in_a_texture_or_along_an_edge():
    kw = dict(center_px=CENTER, scale=4, max_shift_px=140, min_separation_px=16, floor=0.4, valley_max=0.2)
    reps = al.repeats(al.shrink(_lattice(), 4), **kw)
    got = {(round(r.shift_px[0] / 4), round(r.shift_px[1] / 4)) for r in reps}  # in 4-px cells
    assert {(-16, 0), (0, -16), (0, 16), (16, 0)} <= got  # one period (64 px) along u and v
    assert all(du % 16 == 0 and dv % 16 == 0 for du, dv in got)  # and only whole periods
    assert all(r.ncc > 0.8 and r.valley < 0.2 for r in reps)
    assert al.repeats(al.shrink(texture(5)[..., :1], 4), **kw) == []
    assert al.repeats(al.shrink(_edge(), 4), **kw) == []  # along the edge it only falls off: no valley


def test_refinement_improves_a_known_subpixel_shift():
    g = texture(2)
    truth = al.rotation_warp(0.0, CENTER, (3.37, -1.62))
    c = moved(g, truth)
    start = al.rotation_warp(0.0, CENTER, (3.0, -2.0))
    fine = al.refine(g, c, start, scale=1)
    assert fine is not None
    assert np.abs(fine[:, 2] - truth[:, 2]).max() < 0.03
    assert al.score(g, c, fine).residual < 0.5 * al.score(g, c, start).residual


def test_compare_scores_poses_on_shared_pixels_so_a_period_ties():
    u = np.arange(W, dtype=np.float32)
    stripes = np.sin(2 * np.pi * u / 20.0)[None, :, None].repeat(H, 0).repeat(3, 2)  # period 20 px along u
    c = moved(stripes, al.rotation_warp(0.0, CENTER, (7.0, 0.0)))
    a, b = al.compare(stripes, c, [al.rotation_warp(0.0, CENTER, (7.0, 0.0)), al.rotation_warp(0.0, CENTER, (27.0, 0.0))])
    assert a > 0.99 and abs(a - b) < 1e-3
    a, b = al.compare(stripes, c, [al.rotation_warp(0.0, CENTER, (7.0, 0.0)), al.rotation_warp(0.0, CENTER, (17.0, 0.0))])
    assert b < -0.9  # half a period: anti-correlated


@pytest.mark.parametrize("scale", [1, 2])
def test_compare_with_one_best_equals_compare_pair_by_pair(scale):
    goal = al.shrink(texture(3), scale)
    cur = al.shrink(moved(texture(3), al.rotation_warp(2.0, CENTER, (5.0, -3.0))), scale)
    best = al.rotation_warp(2.0, CENTER, (5.0, -3.0))
    rivals = [al.rotation_warp(t, CENTER, (du, dv)) for t, du, dv in ((2.0, 21.0, -3.0), (0.0, 0.0, 0.0), (-4.0, 5.0, 60.0))]
    got = al.compare_with(goal, cur, best, rivals, scale)
    want = [tuple(al.compare(goal, cur, [best, r], scale)) for r in rivals]
    assert got == want  # bit for bit: the verdict's rivals keep their scores
    assert got[0][0] > got[0][1] + 0.2  # and they are scores: the true pose beats one 21 px off


def test_information_is_weak_along_straight_ridges():
    v = np.arange(H, dtype=np.float32)
    ridges = np.sin(2 * np.pi * v / 15.0)[:, None, None].repeat(W, 1).repeat(3, 2)  # invariant along u
    info = al.information(ridges, CENTER)
    t = info[:2, :2]
    assert t[0, 0] < 1e-3 * t[1, 1]  # u (along the ridges) carries no information
    blobs = al.information(texture(3), CENTER)[:2, :2]
    vals = np.linalg.eigvalsh(blobs)
    assert vals[0] > 0.3 * vals[1]  # a blob texture constrains both


def test_normalise_equalises_structure_and_suppresses_flat_gel():
    g = texture(4)
    g[:, W // 2:] *= 0.3  # weaker structure
    g[:H // 2, W // 2:] = np.random.default_rng(5).normal(scale=0.02, size=(H // 2, W // 2, 3))  # flat gel: noise only
    n = al.normalise(g)
    strong, weak = np.abs(n[H // 2 + 20:, 20: W // 2 - 20]).mean(), np.abs(n[H // 2 + 20:, W // 2 + 20: -20]).mean()
    flat = np.abs(n[: H // 2 - 20, W // 2 + 20: -20]).mean()
    assert strong / weak < 3.2  # the 3.3x contrast is reduced (fully equalised far above the floor)
    assert flat < 0.7 * weak  # noise on flat gel is not amplified into structure


def test_band_pass_is_the_blur_minus_the_wide_blur_in_the_input_shape():
    x = texture(3)[..., :1].copy()  # [H, W, 1]: OpenCV's blur drops the channel, band_pass keeps it
    out = al.band_pass(x, 1.5, 12.0)
    want = cv2.GaussianBlur(x, (0, 0), 1.5)[..., None] - al.smooth(x, 12.0).reshape(x.shape)
    assert out.shape == x.shape and np.array_equal(out, want)
    exact = al.band_pass(x, 0.0, 12.0, exact=True)  # no low-pass blur; the full-resolution wide one
    assert np.array_equal(exact, x - cv2.GaussianBlur(x, (0, 0), 12.0)[..., None])
    flat = np.full((H, W), 7.0, np.float32)
    assert np.abs(al.band_pass(flat, 1.0, 16.0)).max() < 1e-4  # a constant (vignetting, drift) is removed


def test_the_warp_of_a_pose_uses_the_calibrations_pixel_to_mm_matrix():
    calib = SensorCalibration(mm_per_px=(0.05, 0.07), center_px=(150.0, 110.0), axes=((0, 1), (1, 0)))
    m = calib.px_to_mm_matrix()
    uv = np.array([[3.0, 4.0], [200.0, 17.5]])
    assert np.allclose((m @ np.c_[uv, np.ones(2)].T).T[:, :2], calib.px_to_mm(uv))
    pose = Pose2D(1.2, -0.7, 4.0)
    back = al.warp_to_pose(al.pose_to_warp(pose, calib), calib)
    assert np.allclose(list(back.as_dict().values()), list(pose.as_dict().values()))


# ---- the cached inverse-compositional aligner (tkc.alignment.GoalAligner) -----------------------

def _small(channels: int, seed: int = 0) -> np.ndarray:
    """A textured field ``[H, W, C]`` (C <= 6: the texture and its negative, channels reversed)."""
    t = texture(seed)
    f = np.concatenate([t, -t[..., ::-1]], axis=2)[..., :channels]
    return np.ascontiguousarray(f)


@pytest.mark.parametrize("channels", [1, 4])
def test_the_cached_aligner_recovers_a_subpixel_shift_and_a_rotation(channels):
    goal = _small(channels)
    truth = al.rotation_warp(3.0, CENTER, (4.37, -2.61))  # full-resolution px, about the sensor's centre
    cur = moved(goal, truth).reshape(goal.shape)
    g2, c2 = al.shrink(goal, 2), al.shrink(cur, 2)
    start = al.rotation_warp(1.0, CENTER, (3.0, -1.5))
    fine = al.refine_scaled(g2, c2, start, 2)
    assert fine is not None
    assert abs(al.warp_angle_deg(fine) - 3.0) < 0.05
    pts = np.array([[80.0, 60.0, 1.0], [240.0, 180.0, 1.0], [*CENTER, 1.0]]).T
    assert np.abs((fine - truth) @ pts).max() < 0.15  # px at full resolution, refined on a 2-px grid
    # the polish at full resolution gets closer still
    polished = al.refine_scaled(goal, cur, fine, 1)
    assert np.abs((polished - truth) @ pts).max() < 0.06
    # contrast-invariant (ECC's gain): the current at a third of the contrast aligns the same
    dim = al.refine_scaled(g2, (c2 / 3.0).astype(np.float32), start, 2)
    assert np.abs((dim - fine) @ pts).max() < 1e-3


def test_the_aligner_is_made_once_per_goal_and_a_new_goal_gets_its_own():
    goal, other = _small(1, seed=4), _small(1, seed=5)
    assert al.aligner(goal) is al.aligner(goal)  # the goal's side is computed once
    assert al.aligner(goal, blur=5) is not al.aligner(goal)  # per pre-filter
    assert al.aligner(other) is not al.aligner(goal)
    truth = al.rotation_warp(0.0, CENTER, (2.3, 1.4))
    start = al.rotation_warp(0.0, CENTER, (2.0, 1.0))
    on_goal = al.refine_scaled(goal, moved(goal, truth).reshape(goal.shape), start, 1)
    on_other = al.refine_scaled(other, moved(other, truth).reshape(other.shape), start, 1)
    assert np.abs(on_goal - truth).max() < 0.05 and np.abs(on_other - truth).max() < 0.05
    # the other goal's own texture, aligned against the first goal's cache, would not find the shift
    wrong = al.aligner(goal).refine(moved(other, truth).reshape(other.shape), start, 1)
    assert wrong is None or np.abs(wrong - truth).max() > 0.05


def test_the_aligner_returns_none_on_too_little_overlap():
    goal = al.shrink(_small(1), 2)
    far = al.rotation_warp(0.0, CENTER, (300.0, 0.0))  # the current lies almost all outside the goal's view
    assert al.refine_scaled(goal, goal, far, 2) is None
    flat = np.zeros_like(goal)  # no contrast in the current: nothing to align
    assert al.refine_scaled(goal, flat, al.rotation_warp(0.0, CENTER), 2) is None


def test_the_aligners_3x3_solve_equals_numpys_regularised_solve():
    from tkc.alignment import _solve3

    rng = np.random.default_rng(0)
    for _ in range(200):  # Gauss-Newton Hessians: symmetric, positive definite, rotation rows ~100x larger
        m = rng.normal(size=(3, 3)) + 3 * np.eye(3)
        h, b = (m @ m.T) * np.array([1.0, 1.0, 100.0])[:, None] * np.array([1.0, 1.0, 100.0]), rng.normal(size=3)
        want = np.linalg.solve(h + np.eye(3) * 1e-9 * np.trace(h), b)
        assert np.allclose(_solve3(h, b), want, rtol=1e-9, atol=0)
    assert _solve3(np.full((3, 3), np.nan), np.ones(3)) is None
    assert _solve3(np.array([[1, 2, 3], [2, 4, 6], [3, 6, 9.0]]) * 1e300, np.ones(3)) is None  # the determinant overflows
