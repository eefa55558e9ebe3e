"""tkc_baselines.ecc: the ECC correspondence (a global Euclidean warp of the images)."""
import cv2
import numpy as np
import pytest
import torch

from tkc import registry
from tkc.errors import ConfigError
from tkc.types import DenseDescriptors
from tkc_testing import blurred_texture, build_from_config


_texture, _build = blurred_texture, build_from_config


def _euclid(img, theta_deg, tx, ty):
    h, w = img.shape[:2]
    m = cv2.getRotationMatrix2D((w / 2, h / 2), theta_deg, 1.0)
    m[:, 2] += (tx, ty)
    return cv2.warpAffine(img, m, (w, h), borderMode=cv2.BORDER_REFLECT), m


def test_ecc_recovers_a_euclidean_warp():
    ecc = _build("correspondence", ["correspondence=ecc"])
    goal = cv2.GaussianBlur(_texture(240, 320), (0, 0), 2.0)
    cur, m = _euclid(goal, 1.5, 25.0, -14.0)  # current(W x) = goal(x) for x -> m x
    kp = np.array([[80.0, 60.0], [240.0, 180.0], [160.0, 120.0]])
    dd = lambda im: DenseDescriptors(torch.zeros(1, 1, 1), torch.zeros(1), torch.zeros(1), im.shape[:2], image=im)
    out = ecc.match(dd(goal), dd(cur), kp)
    want = kp @ m[:, :2].T + m[:, 2]
    assert out.current_uv == pytest.approx(want, abs=0.3)
    assert out.scores.min() > 0.9 and out.heatmaps is None


def test_ecc_needs_images_and_valid_options():
    ecc = _build("correspondence", ["correspondence=ecc"])
    no_img = DenseDescriptors(torch.zeros(1, 1, 1), torch.zeros(1), torch.zeros(1), (10, 10))
    with pytest.raises(ConfigError, match="needs the images"):
        ecc.match(no_img, no_img, np.zeros((2, 2)))
    with pytest.raises(ConfigError, match="init"):
        registry.build("correspondence", {"name": "ecc", "init": "magic"})


def test_ecc_ignores_a_static_illumination():
    """The gel's illumination stays put while the object moves: the high-pass keeps ECC on the object."""
    h, w = 240, 320
    yy, xx = np.mgrid[0:h, 0:w]
    light = (200 * np.exp(-((xx - 100) ** 2 + (yy - 90) ** 2) / (2 * 90.0 ** 2)))[..., None].repeat(3, 2)
    obj = cv2.GaussianBlur(_texture(h, w, seed=5), (0, 0), 2.0).astype(np.float64)
    shifted = np.roll(obj, shift=(6, 18), axis=(0, 1))  # object 18 px right, 6 px down
    goal = (0.6 * light + 0.4 * obj).clip(0, 255).astype(np.uint8)
    cur = (0.6 * light + 0.4 * shifted).clip(0, 255).astype(np.uint8)
    ecc = _build("correspondence", ["correspondence=ecc"])
    dd = lambda im: DenseDescriptors(torch.zeros(1, 1, 1), torch.zeros(1), torch.zeros(1), im.shape[:2], image=im)
    kp = np.array([[120.0, 100.0], [200.0, 150.0]])
    out = ecc.match(dd(goal), dd(cur), kp)
    assert out.current_uv == pytest.approx(kp + [18, 6], abs=0.5)
