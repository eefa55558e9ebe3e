"""The descriptor plugin's contract: grid and pixel coordinates, batching, options and input errors."""
from __future__ import annotations

import numpy as np
import pytest
import torch

from tkc.errors import ConfigError, InputError
from tkc.testing import assert_says
from tkc_classic.argmax import ArgmaxCorrespondence
from tkc_dino.binning import log_bin
from tkc_dino.preprocess import cell_centres, resized_size

# `make` (conftest.py): a DinoDescriptor around a tiny ViT with fixed random weights


def test_resized_size_truncates_like_the_reference():
    assert resized_size(240, 320, 224) == (224, 298)
    assert resized_size(320, 240, 224) == (298, 224)
    assert resized_size(480, 640, 224) == (224, 298)
    assert resized_size(100, 100, 224) == (224, 224)
    assert resized_size(240, 320, None) == (240, 320)


def test_cell_centres_in_sensor_pixels():
    u, v = cell_centres((55, 73), 4, 8, (224, 298), (240, 320))
    assert u.shape == (73,) and v.shape == (55,)
    # patch ix covers resized columns 4ix..4ix+7, centre 4ix+3.5 in tkc's convention, then scaled
    assert u[0].item() == pytest.approx(4 * 320 / 298 - 0.5)
    assert u[72].item() == pytest.approx((4 * 72 + 4) * 320 / 298 - 0.5)
    assert v[54].item() == pytest.approx((4 * 54 + 4) * 240 / 224 - 0.5)
    # no resize: the centre of pixels 0..7 is 3.5
    u, v = cell_centres((3, 3), 4, 8, (16, 16), (16, 16))
    assert u.tolist() == [3.5, 7.5, 11.5]


def test_describe_gives_sensor_grid(make, image):
    d = make()
    img = image(240, 320)
    out = d.describe([img])
    assert len(out) == 1
    dd = out[0]
    assert dd.desc.shape == (17 * 48, 55, 73) and dd.desc.dtype == torch.float32
    assert dd.image_size == (240, 320) and dd.image is img
    assert d.grid_for(240, 320) == (55, 73) and d.channels == 17 * 48
    # a goal keypoint finds its own cell
    iy, ix = dd.nearest_cell(np.array([[160.0, 120.0]]))
    assert abs(dd.u[ix[0]].item() - 160) <= 2.2 and abs(dd.v[iy[0]].item() - 120) <= 2.2


def test_batch_equals_one_by_one_and_sizes_are_grouped(make, image):
    d = make(batch_size=2, load_size=None, bin=False)
    a, b, c = image(48, 64, seed=1), image(48, 64, seed=2), image(40, 40, seed=3)
    together = d.describe([a, c, b])
    alone = [d.describe_one(x) for x in (a, c, b)]
    for t, s in zip(together, alone):
        assert t.desc.shape == s.desc.shape
        torch.testing.assert_close(t.desc, s.desc, rtol=1e-5, atol=1e-5)
    assert together[1].grid_shape == (9, 9) and together[0].grid_shape == (11, 15)


def test_argmax_correspondence_finds_the_same_image(make, image):
    d = make()
    img = image(240, 320, seed=4)
    goal, cur = d.describe([img, img.copy()])
    uv = np.array([[100.0, 80.0], [250.0, 170.0]])
    m = ArgmaxCorrespondence().match(goal, cur, uv)
    want = np.stack([goal.u[goal.nearest_cell(uv)[1]].numpy(), goal.v[goal.nearest_cell(uv)[0]].numpy()], 1)
    np.testing.assert_allclose(m.current_uv, want, atol=1e-4)
    np.testing.assert_allclose(m.scores, 1.0, atol=1e-4)


def test_smaller_than_one_patch(make):
    d = make(load_size=None)
    with pytest.raises(InputError) as e:
        d.describe([np.zeros((6, 20, 3), np.uint8)])
    assert_says(e, says=["a 6x20 px image becomes 6x20 px for the ViT", "smaller than one 8x8 patch"])


@pytest.mark.parametrize(
    "bad,match",
    [
        (np.zeros((10, 10), np.uint8), r"shape \(10, 10\).*expected uint8 \[H, W, 3\]"),
        (np.zeros((10, 10, 3), np.float32), "dtype float32"),
        (np.zeros((0, 10, 3), np.uint8), "empty"),
        ("img.png", "is a str"),
    ],
)
def test_bad_images(make, bad, match):
    with pytest.raises(InputError, match=match):
        make().describe([bad])


def test_single_image_instead_of_list(make):
    with pytest.raises(InputError, match="takes a list of images"):
        make().describe(np.zeros((64, 64, 3), np.uint8))


@pytest.mark.parametrize(
    "options,facts",
    [
        ({"stride": 3}, {"key": "descriptor.stride", "value": 3, "says": "must divide the patch size 8"}),
        ({"stride": 0}, {"key": "descriptor.stride", "value": 0}),
        ({"layer": 4}, {"key": "descriptor.layer", "value": 4, "allowed": "0..3"}),
        ({"layer": -1}, {"key": "descriptor.layer", "value": -1, "allowed": "in [0, 11]"}),
        ({"facet": "attn"}, {"key": "descriptor.facet", "value": "'attn'", "allowed": "one of key, query, value, token"}),
        ({"dtype": "int8"}, {"key": "descriptor.dtype", "value": "'int8'", "allowed": "one of fp32, bf16, fp16"}),
        ({"dtype": "fp16"}, {"says": "fp16 is for cuda"}),
        ({"device": "tpu"}, {"key": "descriptor.device", "value": "'tpu'", "allowed": "one of cpu, cuda, auto"}),
        ({"load_size": 4}, {"key": "descriptor.load_size", "value": 4, "allowed": "in [8, 4096]"}),
        ({"batch_size": 0}, {"key": "descriptor.batch_size", "value": 0, "allowed": ">= 1"}),
    ],
)
def test_bad_options(make, options, facts):
    with pytest.raises(ConfigError) as e:
        make(**options)
    assert_says(e, **facts)


def test_cuda_requested_without_gpu(make, monkeypatch):
    monkeypatch.setattr(torch.cuda, "is_available", lambda: False)
    with pytest.raises(ConfigError) as e:
        make(device="cuda")
    assert_says(e, key="descriptor.device", says=["descriptor.device=cuda", "sees no CUDA GPU"])
    assert make(device="auto").device == torch.device("cpu")


def test_stride_equal_to_patch_and_token_facet(make, image):
    d = make(stride=8, facet="token", bin=False)
    dd = d.describe_one(image(240, 320))
    assert dd.desc.shape == (48, 28, 37)


def test_log_bin_small_grids_clamp_to_border():
    x = torch.arange(2 * 1 * 2, dtype=torch.float32).reshape(1, 2, 1, 2)  # C=2, 1x2 grid
    out = log_bin(x)
    assert out.shape == (1, 34, 1, 2)
    # bin 0 = offset (-1,-1) clamps to (0, 0) for cell (0,0); bin 8 = (+1,+1) clamps to (0,1)
    assert out[0, 0:2, 0, 0].tolist() == x[0, :, 0, 0].tolist()
    assert out[0, 16:18, 0, 0].tolist() == x[0, :, 0, 1].tolist()
    # level 1 = 3x3 mean over the valid cells only: both cells average the two
    assert out[0, 18:20, 0, 0].tolist() == pytest.approx(x[0, :, 0, :].mean(-1).tolist())


@pytest.mark.slow  # DINO on simulated images, twice
def test_a_random_weight_dino_changes_the_default_estimate(vits16_checkpoint):
    # the measurement: with the registration on the contact intensity, a random-weight DINO
    # gave SIFT's dP to 1e-8 mm; the registration now aligns the descriptor's own field
    import math

    from tkc_testing import compose

    from tkc import registry
    from tkc.app import build_rig, obtain_demo, sensor_calibration
    from tkc.pipeline import build_pipeline
    from tkc.types import Pose2D

    dps = {}
    for over in (["descriptor=sift"], ["descriptor=dino_vits16", f"descriptor.weights={vits16_checkpoint}",
                                       "descriptor.load_size=112"]):
        cfg = compose(["task=gear", *over])
        calib = sensor_calibration(cfg["sensor"])
        ctx = registry.BuildContext(task=cfg["task"], seed=0, calibration=calib)
        pipe = build_pipeline(cfg, ctx)
        sensor, robot = build_rig(cfg, ctx)
        with sensor, robot:
            demo = obtain_demo(cfg["task"], sensor, robot, calib)
            robot.release()
            robot.world.offset = Pose2D(1.5, -1.0, 2.0)
            robot.grasp(0.0)
            image = sensor.capture()
        pipe.set_goal(demo)
        assert pipe.field_info["field"].endswith("(projected)") and pipe.field_info["channels"] == 6
        d = pipe.estimate(image).displacement
        dps[over[0]] = d
    a, b = dps.values()
    assert math.hypot(a.x_mm - b.x_mm, a.z_mm - b.z_mm) > 1e-3 or abs(a.theta_deg - b.theta_deg) > 1e-3
