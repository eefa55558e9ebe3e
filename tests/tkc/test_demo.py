import json

import numpy as np
import pytest

from tkc.demo import Demonstration, check_demo_meta, check_keypoints
from tkc.errors import InputError
from tkc.geometry import SensorCalibration
from tkc.testing import assert_says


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
    with pytest.raises(InputError) as e:
        Demonstration(d.image, d.keypoints_uv, 20.0, background=d.image[::2, ::2])
    assert_says(e, says=["background frame is 120x160x3", "goal image is 240x320x3"])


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


META = {"format": "tkc-demo", "version": 1, "keypoints_uv": [[10, 20]], "gripper_width_mm": 20.0}


def test_the_calibration_is_checked_by_its_schema_none_partial_and_full():
    assert check_demo_meta(dict(META), "d.json")["calibration"] == SensorCalibration()
    assert check_demo_meta({**META, "calibration": {"mm_per_px": 0.06}}, "d.json")["calibration"].mm_per_px == (0.06, 0.06)
    full = {"mm_per_px": [0.06, 0.07], "center_px": [150, 110.5], "axes": [[0, 1], [1, 0]], "image_size": [480, 640]}
    got = check_demo_meta({**META, "calibration": full}, "d.json")["calibration"]
    assert got == SensorCalibration((0.06, 0.07), (150.0, 110.5), ((0.0, 1.0), (1.0, 0.0)), (480, 640))


@pytest.mark.parametrize("cal, key, value, allowed", [
    ([1, 2], "calibration", [1, 2], "a mapping {mm_per_px, center_px, axes, image_size}"),
    ({"mm_per_px": 0}, "calibration.mm_per_px[0]", 0, "> 0"),
    ({"mm_per_px": [0.06, -1]}, "calibration.mm_per_px[1]", -1, "> 0"),
    ({"mm_per_px": True}, "calibration.mm_per_px", True, "a list of 2 values"),
    ({"mm_per_px": float("nan")}, "calibration.mm_per_px[0]", "nan", "a finite number"),
    ({"center_px": [1]}, "calibration.center_px[1]", None, "is required"),
    ({"center_px": [1, "a"]}, "calibration.center_px[1]", "a", "a number"),
    ({"axes": [[1, 0], [0]]}, "calibration.axes[1][1]", None, "is required"),
    ({"axes": [1, 0]}, "calibration.axes[0]", 1, "a list of 2 values"),
    ({"axes": [[2, 0], [0, 1]]}, "calibration.axes", [[2, 0], [0, 1]], "a 2x2 orthonormal matrix"),
    ({"image_size": [240.5, 320]}, "calibration.image_size[0]", 240.5, "an integer"),
    ({"image_size": [240, 0]}, "calibration.image_size[1]", 0, ">= 1"),
    ({"image_size": [True, 320]}, "calibration.image_size[0]", True, "an integer"),
    ({"mm_per_pix": 0.06}, "calibration", "'mm_per_pix'", "its options are: mm_per_px, center_px, axes, image_size"),
])
def test_a_bad_calibration_names_the_key_the_value_what_is_allowed_and_the_file(cal, key, value, allowed):
    """The one formatter's sentence (before: a hand checker's, and the orthonormal axes only at load,
    as a sensor.calibration ConfigError naming no file)."""
    with pytest.raises(InputError) as e:
        check_demo_meta({**META, "calibration": cal}, "D/demo.json")
    kw = {} if value is None else {"value": value}
    assert_says(e, key=key, allowed=allowed, source="'D/demo.json'", says="re-record the demonstration", **kw)
