import json

import numpy as np
import pytest

from tkc.demo import Demonstration, check_keypoints
from tkc.errors import InputError
from tkc.geometry import SensorCalibration


def _demo():
    img = np.random.default_rng(0).integers(0, 255, (240, 320, 3), dtype=np.uint8)
    return Demonstration(img, np.array([[10.0, 20.0], [300.5, 200.0]]), 21.5,
                         SensorCalibration(mm_per_px=(0.07, 0.06)), task="gear", source="test")


def test_round_trip(tmp_path):
    d = _demo()
    d.save(tmp_path / "demo")
    e = Demonstration.load(tmp_path / "demo")
    assert np.array_equal(e.image, d.image)  # PNG is lossless, RGB order preserved
    assert np.allclose(e.keypoints_uv, d.keypoints_uv)
    assert e.gripper_width_mm == 21.5 and e.task == "gear"
    assert e.calibration.mm_per_px == (0.07, 0.06)
    meta = json.loads((tmp_path / "demo" / "demo.json").read_text())
    assert meta["format"] == "tkc-demo" and meta["version"] == 1


def test_missing_and_broken(tmp_path):
    with pytest.raises(InputError, match="no demonstration"):
        Demonstration.load(tmp_path / "nope")
    (tmp_path / "d").mkdir()
    (tmp_path / "d" / "demo.json").write_text("{not json")
    with pytest.raises(InputError, match="not valid JSON"):
        Demonstration.load(tmp_path / "d")
    _demo().save(tmp_path / "e")
    (tmp_path / "e" / "goal.png").write_bytes(b"garbage")
    with pytest.raises(InputError, match="could not be read"):
        Demonstration.load(tmp_path / "e")


def test_keypoints_outside_image():
    with pytest.raises(InputError, match="outside the 320x240 image"):
        check_keypoints([[10, 10], [320, 5]], (240, 320))
    with pytest.raises(InputError, match="list of \\[u, v\\]"):
        check_keypoints([1, 2, 3], (240, 320))


def test_background_round_trip_and_size_check(tmp_path):
    d = _demo()
    d.background = np.full_like(d.image, 90)
    d.save(tmp_path / "demo")
    e = Demonstration.load(tmp_path / "demo")
    assert e.background is not None and np.array_equal(e.background, d.background)
    with pytest.raises(InputError, match="background frame is 120x160x3 but the goal image is 240x320x3"):
        Demonstration(d.image, d.keypoints_uv, 20.0, background=d.image[::2, ::2])


def test_the_gel_calibration_it_was_recorded_with_round_trips_and_is_checked(tmp_path):
    d = _demo()
    d.shape_calibration = {"id": "sha256:0123456789abcdef", "source": "gel.json", "created": "2026-12-19T00:00:00"}
    d.save(tmp_path / "demo")
    assert Demonstration.load(tmp_path / "demo").shape_calibration == d.shape_calibration
    meta_path = tmp_path / "demo" / "demo.json"
    meta = json.loads(meta_path.read_text())
    for bad, what in (({"id": ""}, '"shape_calibration" holds an object'), (3, '"shape_calibration" holds 3'),
                      ({"id": "sha256:1", "source": 5}, '"shape_calibration".source holds 5')):
        meta_path.write_text(json.dumps({**meta, "shape_calibration": bad}))
        with pytest.raises(InputError, match=what):
            Demonstration.load(tmp_path / "demo")
    _demo().save(tmp_path / "plain")  # none configured: the field is absent
    assert "shape_calibration" not in json.loads((tmp_path / "plain" / "demo.json").read_text())
