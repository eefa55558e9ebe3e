"""Synthetic datasets with exact ground truth: a textured goal image warped by known dP."""
from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import pytest

from tkc.demo import Demonstration
from tkc.eval.dataset import write_dataset
from tkc.geometry import SensorCalibration
from tkc.types import Pose2D

KEYPOINTS = [[100.0, 80.0], [220.0, 150.0]]


def texture(h: int = 240, w: int = 320, seed: int = 0) -> np.ndarray:
    """Dense smooth colour noise, uint8 RGB ``[h, w, 3]``."""
    rng = np.random.default_rng(seed)
    img = cv2.GaussianBlur(rng.uniform(0, 1, (h, w, 3)).astype(np.float32), (0, 0), 3.0)
    img = (img - img.min()) / (img.max() - img.min())
    return (img * 255).astype(np.uint8)


def warp(img: np.ndarray, offset: Pose2D, calib: SensorCalibration) -> np.ndarray:
    """The current image of a grasp whose true dP is ``offset``: the object moves by offset^-1."""
    t = offset.inverse().matrix()
    a, s, c = calib.axes_matrix, np.asarray(calib.mm_per_px), np.asarray(calib.center_px)
    lin = np.diag(1 / s) @ a.T @ t[:2, :2] @ a @ np.diag(s)
    b = c - lin @ c + np.diag(1 / s) @ a.T @ t[:2, 2]
    m = np.hstack([lin, b[:, None]])
    return cv2.warpAffine(img, m, (img.shape[1], img.shape[0]), flags=cv2.INTER_LINEAR, borderMode=cv2.BORDER_REFLECT)


def make_dataset(root: Path, n: int = 6, seed: int = 1, range_mm: float = 2.0, theta_deg: float = 2.0,
                 task: str = "syn", small: bool = False) -> Path:
    """``small``: 120x160 images (4x cheaper to describe) for the CLI sweeps."""
    if small:
        calib = SensorCalibration(center_px=(79.5, 59.5), image_size=(120, 160))
        goal, kp = texture(120, 160, seed=seed), np.array(KEYPOINTS) / 2
    else:
        calib, goal, kp = SensorCalibration(), texture(seed=seed), np.array(KEYPOINTS)
    demo = Demonstration(goal, kp, 20.0, calib, task=task, source="sim")
    rng = np.random.default_rng(seed)
    offs = [Pose2D(*rng.uniform(-range_mm, range_mm, 2), float(rng.uniform(-theta_deg, theta_deg))) for _ in range(n)]
    return write_dataset(root, demo, [warp(goal, o, calib) for o in offs], offs)


@pytest.fixture(scope="session")
def syn_dataset(tmp_path_factory) -> Path:
    """A 6-trial synthetic dataset (+-2 mm, +-2 deg), read-only by convention."""
    return make_dataset(tmp_path_factory.mktemp("data") / "syn")


@pytest.fixture(scope="session")
def make_syn():
    return make_dataset


@pytest.fixture(scope="session")
def texture_image():
    return texture
