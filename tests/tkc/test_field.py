"""tkc.field: the registration aligns the chosen descriptor's dense field, so the descriptor
changes the estimate; the multi-channel refinement recovers known warps."""
from __future__ import annotations

import math

import cv2
import numpy as np
from tkc_testing import compose

from tkc import alignment as al
from tkc import registry
from tkc.app import build_rig, obtain_demo, sensor_calibration
from tkc.field import DescriptorField, contact_field, field_of
from tkc.pipeline import build_pipeline
from tkc.types import Pose2D


def _shots(descriptors: list[str], offsets: list[Pose2D], task: str = "key"):
    """{descriptor: [Estimate per offset]} on the same simulated images, and the true offsets."""
    out, truths, images = {}, [], None
    for name in descriptors:
        cfg = compose([f"task={task}", f"descriptor={name}"])
        calib = sensor_calibration(cfg["sensor"])
        ctx = registry.BuildContext(task=cfg["task"], seed=0, calibration=calib)
        pipe = build_pipeline(cfg, ctx)
        sensor, robot = build_rig(cfg, ctx)
        with sensor, robot:
            demo = obtain_demo(cfg["task"], sensor, robot, calib)
            if images is None:
                images = []
                for p in offsets:
                    robot.release()
                    robot.world.offset = p
                    robot.grasp(0.0)
                    images.append(sensor.capture())
                    truths.append(robot.true_offset())
        pipe.set_goal(demo)
        out[name] = [pipe.estimate(im) for im in images]
    return out, truths


def test_swapping_the_descriptor_changes_the_estimate():
    ests, truths = _shots(["contact", "sift", "ncc"], [Pose2D(1.2, -0.8, 2.0), Pose2D(-2.0, 1.0, -3.0)], task="gear")
    names = list(ests)
    for i, a in enumerate(names):
        for b in names[i + 1:]:
            diff = max(math.hypot(ea.displacement.x_mm - eb.displacement.x_mm, ea.displacement.z_mm - eb.displacement.z_mm)
                       for ea, eb in zip(ests[a], ests[b]))
            assert diff > 1e-3, f"descriptor={a} and descriptor={b} gave the same dP within 1 micron"
    for name in names:  # and each is still a good estimate of the gear's offset
        for est, t in zip(ests[name], truths):
            assert est.kind == "full", (name, est.reason)
            assert math.hypot(est.displacement.x_mm - t.x_mm, est.displacement.z_mm - t.z_mm) < 0.15, name


def test_the_contact_descriptor_registers_the_contact_field():
    cfg = compose(["task=gear"])
    d = registry.build("descriptor", {"name": "contact"})
    rng = np.random.default_rng(0)
    img, bg = (rng.uniform(0, 255, (240, 320, 3)).astype(np.uint8) for _ in range(2))
    fn, info = field_of(d, lambda im, b: d.describe_one(im), img, bg)
    f = fn(img, bg)
    assert np.array_equal(f, contact_field(img, bg)) and f.shape[-1] == 1 and info["field"] == "contact"
    assert cfg["descriptor"]["name"] == "contact"  # the default


def test_a_projected_descriptor_field_keeps_the_grid_and_follows_a_shift():
    d = registry.build("descriptor", {"name": "sift"})
    rng = np.random.default_rng(1)
    bg = np.full((240, 320, 3), 120, np.uint8)
    blobs = np.zeros((240, 320, 3), np.float32)
    for _ in range(30):
        cv2.circle(blobs, (int(rng.uniform(40, 280)), int(rng.uniform(40, 200))), int(rng.uniform(4, 12)),
                   tuple(float(v) for v in rng.uniform(20, 60, 3)), -1)
    img = np.clip(bg + cv2.GaussianBlur(blobs, (0, 0), 1.5), 0, 255).astype(np.uint8)
    describe = lambda im, b: d.describe_one(np.clip(128 + 2.0 * (im.astype(np.float32) - bg), 0, 255).astype(np.uint8))
    f = DescriptorField.fit(describe, img, bg)
    g = f(img, bg)
    assert g.shape == (240, 320, 6) and np.isfinite(g).all() and 0 < f.kept <= 1
    # the field of the image shifted by 8 px is the field shifted by 8 px (away from the borders)
    shifted = np.roll(img, 8, axis=1)
    s = f(shifted, bg)
    a, b = g[40:200, 40:272], s[40:200, 48:280]
    assert float((a * b).sum() / math.sqrt((a * a).sum() * (b * b).sum())) > 0.95


def test_multi_channel_refinement_recovers_a_known_warp():
    rng = np.random.default_rng(2)
    field = cv2.GaussianBlur(rng.normal(size=(120, 160, 5)).astype(np.float32), (0, 0), 3.0)
    true = al.rotation_warp(2.0, (80.0, 60.0), (3.4, -2.2))
    cur = cv2.warpAffine(field, true, (160, 120), flags=cv2.INTER_LINEAR, borderMode=cv2.BORDER_REFLECT)
    start = al.rotation_warp(0.0, (80.0, 60.0), (2.0, -1.0))
    w = al.refine_scaled(field, cur, start, 1)
    assert w is not None
    assert np.abs(w[:, 2] - true[:, 2]).max() < 0.05 and abs(al.warp_angle_deg(w) - 2.0) < 0.05
