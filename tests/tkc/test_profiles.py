"""Sensor profiles (sensor.profile=digit): the calibration's geometry, the simulator rendering at
it, and a demonstration of another sensor's geometry refused in one sentence."""
from __future__ import annotations

import json

import pytest

from tkc import profiles
from tkc.errors import ConfigError
from tkc.geometry import SensorCalibration
from tkc.settings import validate
from tkc.testing import assert_says
from tkc_testing import compose


def test_the_digit_profile_is_320x240_at_004_mm_per_px():
    p = profiles.get("digit")
    assert p.calibration.image_size == (240, 320) and p.calibration.mm_per_px == (0.04, 0.04)
    assert p.fps == 60 and p.field_mm == pytest.approx((12.8, 9.6))
    assert profiles.get(None).calibration == SensorCalibration()  # the GelSight Mini by default


def test_sensor_profile_selects_the_calibration_and_measured_keys_win():
    for sensor in ("sim", "replay", "gelsight_mini"):
        over = [f"sensor={sensor}", "sensor.profile=digit"] + (["sensor.source=x"] if sensor == "replay" else [])
        assert validate(compose(over)).calibration.mm_per_px == (0.04, 0.04), sensor
    s = validate(compose(["sensor.profile=digit", "sensor.calibration.center_px=[150,110]"]))
    assert s.calibration.mm_per_px == (0.04, 0.04) and s.calibration.center_px == (150.0, 110.0)
    assert "profile" not in s.plugin("sensor").options  # tkc's key, like calibration, not the plugin's
    assert validate(compose([])).calibration == SensorCalibration()


def test_an_unknown_profile_is_one_sentence(capsys, tmp_path):
    from tkc.cli import main

    assert main(["run", "sensor.profile=dgit", f"hydra.run.dir={tmp_path / 'r'}"]) == 2
    last = capsys.readouterr().err.strip().splitlines()[-1]
    assert last.startswith("tkc: error: sensor.profile must be one of: ")
    assert_says(last, key="sensor.profile", value="dgit", allowed="one of: digit, gelsight_mini",
                says="sensor.calibration: 'tkc calibrate'", source="the override sensor.profile=dgit")


def test_a_demonstration_of_another_geometry_is_refused():
    mini, digit = SensorCalibration(), profiles.get("digit").calibration
    profiles.check_same_sensor(mini, SensorCalibration(mm_per_px=(0.066, 0.066)), "d")  # a refined calibration: fine
    with pytest.raises(ConfigError) as e:
        profiles.check_same_sensor(digit, mini, "the demonstration 'D'")
    assert_says(e, source="the demonstration 'D'", says=[
        "recorded at 320x240 px, 0.04 mm/px", "configured at 320x240 px, 0.0634 mm/px",
        "(sensor.profile, sensor.calibration)", "another sensor's geometry", "record a demonstration with this sensor",
        "(sensor.profile=digit)"])
    with pytest.raises(ConfigError) as e:
        profiles.check_same_sensor(SensorCalibration(mm_per_px=(0.02, 0.02), center_px=(319.5, 239.5),
                                                     image_size=(480, 640)), mini, "d")
    assert_says(e, says=["recorded at 640x480 px, 0.02 mm/px", "configure the demonstration's",
                         "(the demonstration's sensor.calibration)"])


def test_a_demonstration_of_another_mount_or_centre_is_refused():
    """Same image size and mm per pixel, another ``axes`` or ``center_px``: refused, naming both
    values and the fix (before: the demonstration's calibration silently won)."""
    mini = SensorCalibration()
    profiles.check_same_sensor(SensorCalibration(center_px=(159.8, 119.5)), mini, "d")  # sub-pixel: the same
    with pytest.raises(ConfigError) as e:
        profiles.check_same_sensor(SensorCalibration(axes=((1, 0), (0, 1))), mini, "the demonstration 'D'")
    assert_says(e, source="the demonstration 'D'", says=[
        "recorded with axes [[1,0],[0,1]]", "configured with axes [[1,0],[0,-1]]", "(sensor.profile, sensor.calibration)",
        "another mount or calibration", "re-record the demonstration", "sensor.calibration.axes=[[1,0],[0,1]]"])
    with pytest.raises(ConfigError) as e:
        profiles.check_same_sensor(SensorCalibration(center_px=(170, 100), axes=((0, 1), (1, 0))), mini, "d")
    assert str(e.value).startswith("d was recorded with center_px [170,100] and axes [[0,1],[1,0]] but the sensor is "
                                   "configured with center_px [159.5,119.5] and axes [[1,0],[0,-1]]")
    assert str(e.value).endswith("or set sensor.calibration.center_px=[170,100] sensor.calibration.axes=[[0,1],[1,0]] "
                                 "(the demonstration's)")


@pytest.mark.slow  # closed loops
def test_a_digit_geometry_run_converges_and_its_demonstration_is_refused_by_a_mini(tmp_path):
    from tkc import loop

    for seed in (0, 1):
        s = loop.run(compose(["task=gear", f"seed={seed}", "sensor.profile=digit"]), tmp_path / f"run{seed}")
        assert s["status"] == "converged" and s["success"], s
        assert s["final_error_mm"] < 0.25
    demo = json.loads((tmp_path / "run0" / "demo" / "demo.json").read_text())
    assert demo["calibration"]["mm_per_px"] == [0.04, 0.04]
    with pytest.raises(ConfigError) as e:
        loop.run(compose(["task=gear", f"task.demo={tmp_path / 'run0' / 'demo'}"]), tmp_path / "mini")
    assert_says(e, says=["another sensor's geometry", "(sensor.profile=digit)"])
    assert not (tmp_path / "mini" / "iterations.jsonl").exists()


def test_a_digit_shaped_320x240_video_goes_through_the_adapters_unscaled(tmp_path):
    """A 320x240 MJPG stream (a DIGIT's frame shape) through the OpenCV adapter (as a camera with
    width/height 320x240 and no crop) and the replay sensor: 240x320 images, not cropped or scaled."""
    import cv2
    import numpy as np

    from tkc_gelsight.replay import ReplaySensor
    from tkc_gelsight.sensor import GelSightMini

    path = tmp_path / "digit.avi"
    vw = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"MJPG"), 30.0, (320, 240))
    assert vw.isOpened()
    frame = np.zeros((240, 320, 3), np.uint8)
    frame[:, :160] = (200, 60, 20)  # BGR: the left half blue, the right half dark
    for _ in range(20):
        vw.write(frame)
    vw.release()
    with GelSightMini(device=str(path), width=320, height=240, crop=0.0, warmup_frames=0, frame_timeout_s=2.0) as s:
        a = s.capture()
    with ReplaySensor(source=str(path)) as r:
        b = r.capture()
    for img in (a, b):
        assert img.shape == (240, 320, 3)
        assert abs(float(np.median(img[:, :150, 2])) - 200) < 8  # RGB: blue channel of the left half
        assert float(np.median(img[:, 170:, 2])) < 10  # the right half: nothing cropped or shifted


# ---- a sensor declares its geometry (issue 21, item 9) -------------------------------------------

CAM = '''
import numpy as np
from tkc.interfaces import Sensor

class Cam(Sensor):
    """A third-party sensor that declares no geometry (no profile, no YAML)."""
    def capture(self):
        return np.zeros((480, 640, 3), np.uint8)

class MiniCam(Cam):
    profile = "gelsight_mini"

class HwCam(Cam):
    is_hardware = True
'''


@pytest.fixture
def cam_site(tmp_path, monkeypatch):
    """``sensor=cam`` (declares nothing) and ``sensor=minicam`` (``profile = "gelsight_mini"``),
    installed as real entry points (a test-local dist-info on sys.path)."""
    site = tmp_path / "site"
    (site / "tkc_cam").mkdir(parents=True)
    (site / "tkc_cam" / "__init__.py").write_text(CAM)
    info = site / "tkc_cam-0.1.0.dist-info"
    info.mkdir()
    (info / "METADATA").write_text("Metadata-Version: 2.1\nName: tkc-cam\nVersion: 0.1.0\n")
    (info / "entry_points.txt").write_text("[tkc.sensor]\ncam = tkc_cam:Cam\nminicam = tkc_cam:MiniCam\nhwcam = tkc_cam:HwCam\n")
    monkeypatch.syspath_prepend(str(site))
    return site


def test_the_builtin_sensors_declare_their_geometry():
    from tkc import registry

    for name, profile in (("sim", "gelsight_mini"), ("gelsight_mini", "gelsight_mini"), ("digit", "digit"),
                          ("replay", "gelsight_mini")):
        assert registry.load("sensor", name).profile == profile, name
        assert profiles.declared_profile(name) == profile
    assert validate(compose(["sensor=digit"])).calibration == profiles.get("digit").calibration


def test_a_sensor_without_a_declared_geometry_is_refused_in_one_sentence(cam_site):
    from tkc.config import plugin_defaults
    from tkc_cam import Cam, MiniCam

    node = plugin_defaults("sensor", "cam", Cam)  # what `sensor=cam` composes without a YAML
    assert node["profile"] is None
    assert node["calibration"]["mm_per_px"] is None and node["calibration"]["image_size"] is None
    with pytest.raises(ConfigError) as e:  # before: silently the GelSight Mini's 0.0634 mm/px, 240x320
        validate({"sensor": node})
    msg = str(e.value)
    assert msg.startswith("sensor 'cam' declares no geometry (image size and mm per pixel") and "\n" not in msg
    assert "set sensor.profile (one of: digit, gelsight_mini)" in msg
    assert "sensor.calibration.mm_per_px and sensor.calibration.image_size" in msg
    # declaring it in the config: a profile, or the measured calibration (centre: the image's)
    assert validate({"sensor": {**node, "profile": "digit"}}).calibration == profiles.get("digit").calibration
    cal = validate({"sensor": {**node, "calibration": {**node["calibration"], "mm_per_px": [0.02, 0.02],
                                                        "image_size": [480, 640]}}}).calibration
    assert cal.image_size == (480, 640) and cal.mm_per_px == (0.02, 0.02) and cal.center_px == (319.5, 239.5)
    with pytest.raises(ConfigError, match=r"no sensor.calibration.image_size\)"):  # half a geometry is none
        validate({"sensor": {**node, "calibration": {"mm_per_px": 0.02}}})
    # a plugin that declares its profile needs nothing more
    mini = plugin_defaults("sensor", "minicam", MiniCam)
    assert mini["profile"] == "gelsight_mini"
    assert validate({"sensor": mini}).calibration == SensorCalibration()
    assert validate({"sensor": {"name": "minicam"}}).calibration == SensorCalibration()
    with pytest.raises(ConfigError) as e:
        validate({"sensor": {"name": "cam"}})  # a hand-written config node: the same rule
    assert_says(e, value="cam", says=["declares no geometry", "sensor.profile", "sensor.calibration.mm_per_px"])


def test_plugins_check_fails_a_sensor_that_declares_no_geometry(cam_site, monkeypatch):
    """``tkc plugins --check``: FAILED with the sentence, never "skipped" (also a hardware sensor,
    which is otherwise skipped away from its device)."""
    from tkc import config, testing

    monkeypatch.setattr(config, "_registered", False)  # the test-local plugins' options registered anew

    for name in ("cam", "hwcam"):
        r = testing.check("sensor", name)
        assert (r.status, r.check) == ("failed", "build"), r
        assert r.message.startswith(f"ConfigError: sensor {name!r} declares no geometry (image size and mm per pixel")
