import cv2
import torch
import numpy as np
import pytest

from tkc_classic.argmax import ArgmaxCorrespondence
from tkc_classic.sift import DenseSift


def _texture(seed=0, shape=(240, 320)):
    rng = np.random.default_rng(seed)
    img = cv2.GaussianBlur(rng.uniform(0, 255, shape).astype(np.float32), (0, 0), 3)
    img = cv2.normalize(img, None, 0, 255, cv2.NORM_MINMAX)
    return np.repeat(img[..., None], 3, 2).astype(np.uint8)


def _shift(img, dx, dy):
    m = np.float32([[1, 0, dx], [0, 1, dy]])
    return cv2.warpAffine(img, m, img.shape[1::-1], flags=cv2.INTER_CUBIC, borderMode=cv2.BORDER_REFLECT)


KP = np.array([[100.0, 80.0], [220.0, 150.0], [160.0, 120.0]])


@pytest.mark.parametrize("dx,dy", [(8, -4), (-12, 6), (0, 0)])
def test_argmax_finds_grid_shift_with_high_score(dx, dy):
    g, c = _texture(), None
    c = _shift(g, dx, dy)
    d = DenseSift()
    m = ArgmaxCorrespondence().match(d.describe_one(g), d.describe_one(c), KP)
    assert np.allclose(m.current_uv, KP + [dx, dy], atol=2.01)
    assert (m.scores > 0.9).all() and m.heatmaps.shape[0] == 3


def test_ncc_refinement_is_subpixel():
    g = _texture(1)
    c = _shift(g, 5.4, -3.3)
    d = DenseSift()
    dg, dc = d.describe_one(g), d.describe_one(c)  # described once, matched twice
    coarse = ArgmaxCorrespondence().match(dg, dc, KP)
    fine = ArgmaxCorrespondence(refine="ncc").match(dg, dc, KP)
    truth = KP + [5.4, -3.3]
    assert np.abs(fine.current_uv - truth).max() < 0.25
    assert np.abs(fine.current_uv - truth).max() < np.abs(coarse.current_uv - truth).max()


def _corner_image(x0):
    img = np.full((240, 320), 60, np.uint8)
    cv2.rectangle(img, (x0, 60), (x0 + 240, 300), 200, -1)
    img = cv2.GaussianBlur(img, (0, 0), 2)
    noise = np.random.default_rng(x0).normal(0, 2, img.shape)
    return np.repeat(np.clip(img + noise, 0, 255)[..., None], 3, 2).astype(np.uint8)


def test_mutual_check_rejects_the_opposite_corner():
    # goal: both top corners in view; current: shifted right so the right corner left the image
    g, c = _corner_image(40), _corner_image(110)
    kp = np.array([[40.0, 60.0], [280.0, 60.0]])
    d = DenseSift()
    dg, dc = d.describe_one(g), d.describe_one(c)  # described once, matched twice
    plain = ArgmaxCorrespondence(mutual=False).match(dg, dc, kp)
    m = ArgmaxCorrespondence(mutual=True).match(dg, dc, kp)
    assert np.allclose(m.current_uv[0], [110, 60], atol=4) and m.valid[0]
    assert not m.valid[1]  # whatever it matched, it is not the right corner any more
    assert plain.valid is None


def test_rgb_sift_describes_each_channel():
    img = _texture(4)
    img[..., 0] = 255 - img[..., 0]  # a red slope opposite to the green/blue ones: grey would mute it
    gray = DenseSift(channels="gray").describe_one(img)
    rgb = DenseSift(channels="rgb").describe_one(img)
    assert gray.desc.shape[0] == 128 and rgb.desc.shape[0] == 384
    assert rgb.desc.shape[1:] == gray.desc.shape[1:] and torch.equal(rgb.u, gray.u)
