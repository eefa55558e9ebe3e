"""The capture path against real MJPG .avi files read through cv2.VideoCapture."""
import time

import numpy as np
import pytest

from tkc.errors import HardwareError, InputError
from tkc_gelsight.sensor import GelSightMini
from tkc_gelsight.replay import ReplaySensor
from tkc.demo import write_image

from .conftest import frame_index, make_frame


def test_capture_delivers_cropped_rgb_after_warmup(avi):
    path = avi(40)
    with GelSightMini(device=str(path), warmup_frames=5, frame_timeout_s=1.0) as s:
        img = s.capture()
        assert img.shape == (240, 320, 3) and img.dtype == np.uint8
        # border cropped: no dark pixels; BGR (40,120,200) -> RGB red ~200, blue ~40
        assert abs(float(np.median(img[..., 0])) - 200) < 6 and abs(float(np.median(img[..., 2])) - 40) < 6
        assert img[..., 0].min() > 120
        assert frame_index(img) >= 5  # the warm-up frames were discarded
        assert s.last_timestamp > 0 and abs(time.time() - s.last_timestamp) < 1.0


def test_capture_serves_the_newest_frame_not_a_stale_buffered_one(avi):
    path = avi(28)  # 25 fps file played at its own rate, like a live camera
    with GelSightMini(device=str(path), warmup_frames=0, frame_timeout_s=1.0) as s:
        first = frame_index(s.capture())
        time.sleep(0.4)  # ~10 frames arrive meanwhile
        later = frame_index(s.capture())
        assert later - first >= 6, (first, later)  # skipped the buffered ones


def test_frozen_stream_reconnects_once(avi):
    path = avi(12)
    with GelSightMini(device=str(path), warmup_frames=0, frame_timeout_s=0.5) as s:
        time.sleep(0.7)  # the file (12 frames, 0.5 s) ends: the stream is "frozen"
        s.capture()  # newest frame already consumed? wait for a new one -> reconnect
        img = s.capture()
        assert s.reconnects == 1
        assert img.shape == (240, 320, 3)


def test_unplugged_sensor_fails_with_a_clear_sentence(avi):
    path = avi(8)
    s = GelSightMini(device=str(path), warmup_frames=0, frame_timeout_s=0.4)
    s.connect()
    try:
        time.sleep(0.5)
        path.unlink()  # unplugged: reopening fails too
        with pytest.raises(HardwareError, match="frozen or unplugged.*replug"):
            for _ in range(3):
                s.capture()
    finally:
        s.disconnect()


def test_no_reconnect_option_fails_without_retry(avi):
    path = avi(5)
    with GelSightMini(device=str(path), warmup_frames=0, frame_timeout_s=0.3, reconnect=False) as s:
        with pytest.raises(HardwareError, match="no new frame for 0.3 s"):
            for _ in range(10):
                s.capture()
        assert s.reconnects == 0


def test_unreadable_device_is_a_hardware_error(tmp_path):
    bad = tmp_path / "not_a_video.avi"
    bad.write_bytes(b"garbage" * 10)
    with pytest.raises(HardwareError, match="could not open|delivered no image"):
        GelSightMini(device=str(bad), open_timeout_s=0.5).connect()


def test_replay_video_through_the_same_crop(avi):
    path = avi(6)
    s = ReplaySensor(str(path), loop=True)
    idx = [frame_index(s.capture()) for _ in range(8)]
    assert idx == [0, 1, 2, 3, 4, 5, 0, 1]
    img = s.capture()
    assert img.shape == (240, 320, 3) and img[..., 0].min() > 120  # raw frames: vendor crop applied


def test_replay_folder_in_name_order_without_loop(tmp_path):
    for i in (2, 0, 1):
        write_image(tmp_path / f"{i:03d}.png", make_frame(i, 240, 320)[..., ::-1])  # RGB on disk
    s = ReplaySensor(str(tmp_path), loop=False)
    imgs = [s.capture() for _ in range(3)]
    assert [frame_index(i) for i in imgs] == [0, 1, 2]
    # frames already at 240x320 are not cropped again: the dark border stays
    assert imgs[0][0, 0].max() == 0
    with pytest.raises(InputError, match="no more frames"):
        s.capture()


def test_replay_bad_source(tmp_path):
    with pytest.raises(InputError, match="does not exist"):
        ReplaySensor(str(tmp_path / "none")).capture()
    with pytest.raises(InputError, match="holds no images"):
        ReplaySensor(str(tmp_path)).capture()
