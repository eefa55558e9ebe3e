"""Calibrate on simulated ball presses, reconstruct held-out presses against the exact truth
(the simulator's deformed gel), and every refusal as one sentence."""
from __future__ import annotations

import json

import numpy as np
import pytest
from shape_testing import CALIBRATION, HELD_OUT, MM_PER_PX, calibration, presses

from tkc.errors import InputError
from tkc.shape import Calibration, calibrate, reconstruct
from tkc.shape.metrics import fit_sphere, height_errors_um


def test_every_simulated_press_is_used():
    c = calibration()
    assert [p.circle is not None for p in c.presses] == [True] * len(CALIBRATION)
    for p, (_, depth, _) in zip(c.presses, CALIBRATION):  # from the circle's radius: rough where the rim is steep
        assert p.depth_mm == pytest.approx(depth, rel=0.35)
    assert c.fit["slope_rms_contact"] < 0.12


@pytest.mark.parametrize("k", range(len(HELD_OUT)))
def test_held_out_presses_reconstruct_within_tolerance(k):
    bg, _, held = presses()
    p, diameter = held[k], HELD_OUT[k][0]
    s = reconstruct(p.image, bg, calibration())
    assert s.height_mm.dtype == np.float32 and s.height_mm.shape == (240, 320)
    contact = p.indent_mm > 0
    rms, worst = height_errors_um(s.height_mm, p.height_mm, contact)
    assert rms < 50 and worst < 100, (rms, worst)  # measured 16-44 µm RMS, 36-83 µm max
    assert s.depth_mm == pytest.approx(float(p.height_mm.max()), abs=0.08)
    # the calibration recovers the simulated ball's diameter (sphere fit above 30 % of the peak)
    d, _ = fit_sphere(s.height_mm, MM_PER_PX)
    assert d == pytest.approx(diameter, rel=0.12)
    n = s.normals
    assert np.allclose(np.linalg.norm(n, axis=-1), 1, atol=1e-5)
    assert (n[..., 2] > 0).all()


def test_a_flat_frame_reconstructs_flat():
    r = __import__("shape_testing").renderer()
    import torch

    bg, _, _ = presses()
    flat = r.render(torch.zeros(240 + 2 * r.margin_px, 320 + 2 * r.margin_px), np.random.default_rng(5))
    s = reconstruct(flat, bg, calibration())
    assert np.abs(s.height_mm).max() < 0.005
    assert s.contact_area_mm2 < 0.5


def test_the_calibration_file_round_trips(tmp_path):
    c = calibration()
    c.save(tmp_path / "gel.json")
    back = Calibration.load(tmp_path / "gel.json")
    assert back.mm_per_px == c.mm_per_px and back.image_size == (240, 320)
    bg, _, held = presses()
    a = reconstruct(held[0].image, bg, c).height_mm
    b = reconstruct(held[0].image, bg, back).height_mm
    assert np.abs(a - b).max() < 1e-4
    meta = json.loads((tmp_path / "gel.json").read_text())
    assert meta["format"] == "tkc-shape-calibration" and meta["version"] == 1 and meta["ball_mm"] == [4.0, 6.0, 8.0]


def _one_sentence(e: pytest.ExceptionInfo) -> str:
    msg = str(e.value)
    assert "\n" not in msg and "Traceback" not in msg
    return msg


def test_a_press_without_contact_is_named_with_its_reason():
    bg, cal, _ = presses()
    c = calibrate([("empty.png", bg, 6.0), ("p.png", cal[0].image, 6.0)], bg, MM_PER_PX)
    assert c.presses[0].circle is None and "shows no contact" in c.presses[0].reason
    with pytest.raises(InputError) as e:
        calibrate([("empty.png", bg, 6.0)], bg, MM_PER_PX)
    assert "no usable ball press: empty.png shows no contact" in _one_sentence(e)


def test_a_ball_too_small_for_its_contact_is_refused():
    bg, cal, _ = presses()
    with pytest.raises(InputError) as e:
        calibrate([("p.png", cal[3].image, 2.0)], bg, MM_PER_PX)
    assert "impossible for a 2 mm ball" in _one_sentence(e) and "--ball-mm" in str(e.value)


def test_a_contact_cut_by_the_border_is_refused():
    from tkc_sim.presses import ball_press

    r = __import__("shape_testing").renderer()
    bg, _, _ = presses()
    p = ball_press(r, 6.0, 0.9, (318, 120), np.random.default_rng(1), new_capture=False)
    c = calibrate([("edge.png", p.image, 6.0), ("ok.png", presses()[1][0].image, 6.0)], bg, MM_PER_PX)
    assert c.presses[0].circle is None and "cut by the image border" in c.presses[0].reason


def test_mismatched_image_sizes_are_one_sentence():
    bg, cal, held = presses()
    with pytest.raises(InputError) as e:
        calibrate([("p.png", cal[0].image[:200], 6.0)], bg, MM_PER_PX)
    assert "is 200x320 but the background is 240x320" in _one_sentence(e)
    with pytest.raises(InputError) as e:
        reconstruct(np.ascontiguousarray(held[0].image[::2, ::2]), bg[::2, ::2], calibration())
    assert "the image is 120x160 but the calibration was made on 240x320 images" in _one_sentence(e)


def test_another_sensors_background_is_one_sentence():
    bg, _, held = presses()
    other = np.clip(bg.astype(int)[:, :, ::-1] + 60, 0, 255).astype(np.uint8)
    with pytest.raises(InputError) as e:
        reconstruct(held[0].image, other, calibration())
    assert "another sensor or lighting?" in _one_sentence(e)


@pytest.mark.parametrize("content,expected", [
    ("{not json", "is not valid JSON"),
    ('{"format": "other"}', "is not a tkc shape calibration"),
    ('{"format": "tkc-shape-calibration", "version": 0}', "has version 0, this tkc reads version 1"),
    ('{"format": "tkc-shape-calibration", "version": 1, "mm_per_px": [0.06, 0.06]}', "is damaged"),
])
def test_a_corrupt_or_old_calibration_file_is_one_sentence(tmp_path, content, expected):
    f = tmp_path / "gel.json"
    f.write_text(content)
    with pytest.raises(InputError) as e:
        Calibration.load(f)
    assert expected in _one_sentence(e) and "tkc shape calibrate" in str(e.value)


def test_a_damaged_model_is_one_sentence(tmp_path):
    d = calibration().as_dict()
    d["model"]["coef"] = d["model"]["coef"][:-3]
    (tmp_path / "gel.json").write_text(json.dumps(d))
    with pytest.raises(InputError) as e:
        Calibration.load(tmp_path / "gel.json")
    assert "is damaged" in _one_sentence(e)


def test_a_missing_calibration_file_is_one_sentence(tmp_path):
    with pytest.raises(InputError) as e:
        Calibration.load(tmp_path / "none.json")
    assert "does not exist" in _one_sentence(e)


def test_balance_weighs_the_contact_samples_by_the_inverse_of_their_density():
    from tkc.shape.calibration import balance_weights

    xy = np.array([[-0.9, -0.9]] * 3 + [[0.9, 0.9]] + [[0.0, 0.0]] * 2)  # 3 in one cell, 1 in another; 2 flat
    grad = np.array([[0.1, 0.0]] * 4 + [[0.0, 0.0]] * 2)
    w = balance_weights(xy, grad)
    assert w[4] == w[5] == 1.0  # flat samples keep their weight
    assert w[3] == pytest.approx(3 * w[0]) and w[:4].mean() == pytest.approx(1.0)
    assert 3 * w[0] == pytest.approx(w[3])  # each cell's contact samples weigh alike in total
