"""Coarse contact registration: recovers a shift whose keypoints left the view, picks the least
shift where the images leave a direction open, and says when it cannot tell."""
from __future__ import annotations

import numpy as np
import pytest

from tkc.registration import contact_strength, register, register_images

H, W = 240, 320


def _background(seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    ramp = np.linspace(90, 150, W)[None, :, None] + np.linspace(0, 30, H)[:, None, None]
    return np.clip(ramp + rng.normal(0, 2, (H, W, 3)), 0, 255).astype(np.uint8)


def _press(bg: np.ndarray, top: int, left: int, right: int, seed: int) -> np.ndarray:
    """A block's top edge (row ``top``) and side edges pressed into the gel; other rows untouched."""
    img = bg.astype(np.float32).copy()
    rows = slice(max(top, 0), H)
    if 0 <= top < H:
        img[top : top + 3, max(left, 0) : min(right, W)] += (60, -20, 30)
    for col in (left, right):
        if 0 <= col < W - 3:
            img[rows, col : col + 3] += (40, -15, 25)
    noise = np.random.default_rng(seed).normal(0, 1.5, img.shape)
    return np.clip(img + noise, 0, 255).astype(np.uint8)


def test_recovers_a_shift_that_moved_both_corners_out_of_view():
    bg = _background()
    goal = _press(bg, top=66, left=19, right=300, seed=1)
    # the object moved up 70 px and left 48 px: both top corners are now outside the image
    current = _press(bg, top=66 - 70, left=19 - 48, right=300 - 48, seed=2)
    r = register_images(goal, current, bg, max_shift_px=120)
    assert r is not None and r.ncc > 0.5
    du, dv = r.shift_px
    assert abs(du - (-48)) <= 4
    # z is only bounded (the top edge left the view, >= 67 px up): the least shift that explains
    # it, up to the band-pass's 16 px reach beyond the true 70 px
    assert -70 - 16 <= dv <= -64


def test_open_direction_takes_the_least_shift():
    bg = _background()
    g = np.zeros((60, 80), np.float32)
    g[20, :] = 1.0  # one horizontal edge: a shift along it is invisible
    c = np.zeros_like(g)
    c[26, :] = 1.0
    r = register(g, c, max_shift=15)
    assert r is not None and r.shift_px == (0.0, 6.0) and r.ncc > 0.99


def test_flat_images_give_no_registration():
    bg = _background()
    g = contact_strength(bg, bg)
    assert float(g.max()) == 0.0
    assert register(g, g.copy(), max_shift=10) is None


def test_too_little_overlap_is_never_chosen():
    g = np.random.default_rng(3).random((20, 20)).astype(np.float32)
    r = register(g, g.copy(), max_shift=15, min_overlap=0.5)
    assert r is not None and r.shift_px == (0.0, 0.0) and r.overlap == pytest.approx(1.0)


@pytest.mark.parametrize("shift", [(-60, 35), (72, -50), (10, 70)])
def test_real_gelsight_contact_moved_across_the_sensor(shift):
    # a real GelSight Mini ball press (shipped with tkc_sim) moved by a known shift over the real
    # background, with fresh sensor noise: the registration recovers it to the map's 4 px cells
    import cv2

    from tkc_sim.check import DATA

    bg = np.load(DATA / "gelsight_mini_taxim.npz")["background"]
    press = np.load(DATA / "gelsight_mini_balls.npz")["imgs"][3]
    diff = press.astype(np.float32) - bg
    moved = cv2.warpAffine(diff, np.float32([[1, 0, shift[0]], [0, 1, shift[1]]]), (W, H), borderValue=0)
    current = np.clip(bg + moved + np.random.default_rng(4).normal(0, 1.0, diff.shape), 0, 255).astype(np.uint8)
    r = register_images(press, current, bg, max_shift_px=120)
    assert r is not None and r.ncc > 0.8
    assert np.hypot(r.shift_px[0] - shift[0], r.shift_px[1] - shift[1]) <= 4.5
