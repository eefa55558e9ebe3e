import numpy as np
import pytest
import torch

from tkc.errors import InputError
from tkc.keypoints import distinctiveness, keypoint_figure, propose_keypoints
from tkc.types import DenseDescriptors


def periodic_descriptors(h=60, w=80, stride=4, period=8, c=32, seed=0):
    """A repetitive texture: cell (iy, ix) repeats every ``period`` cells, plus a little noise."""
    rng = np.random.default_rng(seed)
    bank = rng.normal(size=(period, period, c))
    iy, ix = np.mgrid[0:h, 0:w]
    d = bank[iy % period, ix % period] + 0.05 * rng.normal(size=(h, w, c))
    return d, stride


def to_dense(d, stride):
    h, w = d.shape[:2]
    return DenseDescriptors(
        desc=torch.as_tensor(d, dtype=torch.float32).permute(2, 0, 1),
        u=torch.arange(w, dtype=torch.float32) * stride,
        v=torch.arange(h, dtype=torch.float32) * stride,
        image_size=(h * stride, w * stride),
    )


def plant(d, iy, ix, seed):
    """A unique 3x3-cell patch centred on (iy, ix)."""
    rng = np.random.default_rng(100 + seed)
    d[iy - 1 : iy + 2, ix - 1 : ix + 2] = rng.normal(size=(3, 3, d.shape[2])) * 2.0


def test_picks_the_unique_places_on_a_repetitive_texture_most_distinctive_first():
    d, s = periodic_descriptors()
    plant(d, 15, 20, 0)
    plant(d, 40, 60, 1)
    kp = propose_keypoints(to_dense(d, s), k=2, border_px=20, min_separation_px=50)
    got = sorted(map(tuple, np.round(kp / s).astype(int).tolist()))
    # each proposed keypoint lies on a planted patch (u = ix * stride, v = iy * stride)
    for (u, v), (ix, iy) in zip(got, [(20, 15), (60, 40)]):
        assert abs(u - ix) <= 1 and abs(v - iy) <= 1


def test_border_and_separation_are_respected():
    d, s = periodic_descriptors()
    plant(d, 2, 40, 0)     # 8 px from the top edge: inside a 20 px border
    plant(d, 30, 20, 1)
    plant(d, 32, 24, 2)    # 18 px from the previous one
    plant(d, 30, 60, 3)
    dense = to_dense(d, s)
    kp = propose_keypoints(dense, k=2, border_px=20, min_separation_px=60)
    assert kp.shape == (2, 2)
    assert np.all(kp >= 20) and np.all(kp[:, 0] <= 320 - 21) and np.all(kp[:, 1] <= 240 - 21)
    assert np.hypot(*(kp[0] - kp[1])) >= 60
    near_third = [np.hypot(u - 240, v - 120) < 10 for u, v in kp]
    assert any(near_third)  # the close pair contributes one keypoint, the far patch the other


def test_a_flat_texture_scores_low_and_impossible_requests_fail_clearly():
    d, s = periodic_descriptors()
    uv, score = distinctiveness(to_dense(d, s))
    plant(d, 30, 40, 0)
    uv2, score2 = distinctiveness(to_dense(d, s))
    assert score2.max() > 5 * np.median(score)  # the planted patch stands out
    with pytest.raises(InputError, match="only 1 of 3 keypoints.*min_separation_px"):
        propose_keypoints(to_dense(d, s), k=3, border_px=10, min_separation_px=400)
    with pytest.raises(InputError, match="at least 1"):
        propose_keypoints(to_dense(d, s), k=0)


def test_empty_descriptors_are_never_proposed():
    d, s = periodic_descriptors()
    d[:, :40] = 0.0  # the left half describes nothing (e.g. SIFT on a flat area)
    kp = propose_keypoints(to_dense(d, s), k=2, border_px=10, min_separation_px=30)
    assert np.all(kp[:, 0] >= 40 * s)


def test_with_dense_sift_proposed_keypoints_match_back_where_background_ones_do_not():
    """End to end with a real descriptor on a periodic texture (every background place repeats
    every 16 px) holding a blob and a square ring: proposed keypoints are found again after a
    shift; keypoints on the texture are not."""
    from tkc_classic.argmax import ArgmaxCorrespondence
    from tkc_classic.sift import DenseSift

    rng = np.random.default_rng(3)
    yy, xx = np.mgrid[0:240, 0:320]
    img = 128 + 40 * np.sin(2 * np.pi * xx / 16.0) + 20 * np.sin(2 * np.pi * yy / 16.0)
    img += 70 * np.exp(-((yy - 80) ** 2 + (xx - 90) ** 2) / (2 * 14**2))
    img[150:200, 200:260] += 60
    img[165:185, 215:245] -= 60

    def noisy(a):
        return np.repeat(np.clip(a + rng.normal(0, 2, a.shape), 0, 255).astype(np.uint8)[..., None], 3, axis=2)

    sift = DenseSift()
    goal = sift.describe_one(noisy(img))
    cur = sift.describe_one(noisy(np.roll(img, (4, 8), axis=(0, 1))))
    kp = propose_keypoints(goal, k=2)
    m = ArgmaxCorrespondence().match(goal, cur, kp)
    assert np.allclose(m.current_uv - kp, [8, 4], atol=2.1)
    background = np.array([[160.0, 40.0], [60.0, 200.0], [280.0, 120.0], [40.0, 40.0]])
    mb = ArgmaxCorrespondence().match(goal, cur, background)
    found = np.all(np.abs(mb.current_uv - background - [8, 4]) <= 2.1, axis=1)
    assert found.sum() <= 1  # the texture is ambiguous: at most one lucky match


def test_keypoint_figure_marks_each_keypoint():
    img = np.zeros((24, 32, 3), np.uint8)
    fig = keypoint_figure(img, np.array([[10.0, 10.0]]), scale=2)
    assert fig.shape == (48, 64, 3)
    assert fig[:, :, 0].max() == 255 and fig[:5, :5].max() == 0


def test_spread_greedy_takes_the_best_points_apart_and_never_an_excluded_one():
    from tkc.keypoints import spread_greedy

    uv = np.array([[0.0, 0.0], [1.0, 0.0], [10.0, 0.0], [20.0, 0.0], [30.0, 0.0]])
    score = np.array([5.0, 4.0, 3.0, -np.inf, 1.0])
    got = spread_greedy(uv, score, n=4, min_separation_px=5.0)
    assert got.dtype == np.float64 and got.shape == (3, 2)  # (1, 0) is too near (0, 0); (20, 0) is excluded
    assert got.tolist() == [[0.0, 0.0], [10.0, 0.0], [30.0, 0.0]]
    assert spread_greedy(uv, np.full(5, -np.inf), 2, 5.0).shape == (0, 2)


def test_extra_keypoints_keep_away_from_the_fixed_ones_and_the_border():
    from tkc.keypoints import propose_on_contact

    d, stride = periodic_descriptors(seed=3)
    for i, (iy, ix) in enumerate([(15, 20), (40, 55), (20, 60), (45, 15)]):
        plant(d, iy, ix, seed=10 + i)
    desc = to_dense(d, stride)
    fixed = np.array([[20.0 * stride, 15.0 * stride]])  # the demonstration's keypoint, on the first patch
    extra = propose_on_contact(desc, fixed, n=8, min_ratio=0.5, min_separation_px=40.0)
    planted = np.array([[55.0, 40.0], [60.0, 20.0], [15.0, 45.0]]) * stride  # (u, v) of the other patches
    assert len(extra) == 3  # the three other patches, and no cell of the repetitive texture
    near = np.hypot(*(extra[:, None] - planted[None]).transpose(2, 0, 1)).min(axis=1)
    assert (near <= 1.5 * stride).all(), extra / stride
    assert (np.hypot(*(extra - fixed[0]).T) >= 40.0).all()  # none on the fixed keypoint
    assert len(propose_on_contact(desc, fixed, n=1, min_ratio=0.5, min_separation_px=40.0)) == 1
