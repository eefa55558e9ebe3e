"""sensor=digit: the OpenCV reader with the DIGIT's defaults, found by name and serial through the
by-id links, a 320x240 stream delivered unscaled."""
from __future__ import annotations

import cv2
import numpy as np
import pytest
from tkc_testing import compose

from tkc.errors import ConfigError
from tkc.testing import assert_says
from tkc_gelsight.sensor import Digit

from .conftest import fake_tree


def test_a_digit_is_found_by_its_serial_among_two(tmp_path):
    roots = fake_tree(tmp_path, {"video0": ("DIGIT: DIGIT", 0), "video2": ("DIGIT: DIGIT", 0), "video4": ("GelSight Mini R0B", 0)},
                      by_id={"usb-Facebook_DIGIT_D20001-video-index0": "video0",
                             "usb-Facebook_DIGIT_D20002-video-index0": "video2"})
    assert Digit(serial="D20002", **roots).resolve().endswith("video2")
    with pytest.raises(ConfigError) as e:
        Digit(**roots).resolve()
    assert_says(e, key="sensor.serial", says=["2 cameras match 'DIGIT'", "sensor.serial=SERIAL"])


def test_a_320x240_stream_is_delivered_unscaled(tmp_path):
    path = tmp_path / "digit.avi"
    vw = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"MJPG"), 60.0, (320, 240))
    assert vw.isOpened()
    frame = np.zeros((240, 320, 3), np.uint8)
    frame[:, :160] = (200, 60, 20)  # BGR: the left half blue
    for _ in range(20):
        vw.write(frame)
    vw.release()
    with Digit(device=str(path), warmup_frames=0) as s:
        img = s.capture()
    assert img.shape == (240, 320, 3)
    assert abs(float(np.median(img[:, :150, 2])) - 200) < 8 and float(np.median(img[:, 170:, 2])) < 10


def test_sensor_digit_selects_the_digit_profile():
    cfg = compose(["sensor=digit", "robot=sim"])
    assert cfg["sensor"]["name"] == "digit" and cfg["sensor"]["profile"] == "digit"
    from tkc.app import sensor_calibration

    calib = sensor_calibration(cfg["sensor"])
    assert tuple(calib.image_size) == (240, 320) and np.allclose(calib.mm_per_px, 0.04)
