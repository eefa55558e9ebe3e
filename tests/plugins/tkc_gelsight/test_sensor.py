"""tkc_gelsight.sensor: the GelSight Mini's capture path against real MJPG .avi files read through
cv2.VideoCapture (was test_capture.py; its replay cases are test_replay.py's)."""
import time

import numpy as np
import pytest

from tkc.errors import HardwareError
from tkc_gelsight.sensor import GelSightMini

from .conftest import fake_tree, frame_index


def wait_until(condition, what: str, timeout_s: float = 10.0) -> None:
    """Wait for a state of the reader (not for a fixed time: a loaded machine only takes longer)."""
    end = time.monotonic() + timeout_s
    while not condition():
        assert time.monotonic() < end, f"timed out waiting until {what}"
        time.sleep(0.01)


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
        read = s._reader.frames_read
        wait_until(lambda: s._reader.frames_read >= read + 10, "10 more frames arrived")
        later = frame_index(s.capture())
        assert later - first >= 6, (first, later)  # skipped the buffered ones


def test_frozen_stream_reconnects_once(avi):
    path = avi(12)
    with GelSightMini(device=str(path), warmup_frames=0, frame_timeout_s=0.5) as s:
        wait_until(lambda: s._reader.read_failures > 0, "the file ended")  # the stream is "frozen"
        s.capture()  # newest frame already consumed? wait for a new one -> reconnect
        img = s.capture()
        assert s.reconnects == 1
        assert img.shape == (240, 320, 3)


def test_unplugged_sensor_fails_with_a_clear_sentence(avi):
    path = avi(8)
    s = GelSightMini(device=str(path), warmup_frames=0, frame_timeout_s=0.4)
    s.connect()
    try:
        wait_until(lambda: s._reader.read_failures > 0, "the file ended")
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


def test_found_by_name_then_replugged_under_a_new_node(avi, tmp_path):
    """Discovery -> capture; the camera vanishes and comes back as another /dev/video node (as
    after a replug); the reconnect finds it again by name. The "device nodes" are video files."""
    import shutil

    roots = fake_tree(tmp_path / "tree", {"video7": ("GelSight Mini R0B 28DJ-3ENE", 0),
                                          "video8": ("GelSight Mini R0B 28DJ-3ENE", 1)})
    dev, sys_root = tmp_path / "tree" / "dev", tmp_path / "tree" / "sys"
    shutil.copy(avi(10), dev / "video7")
    with GelSightMini(warmup_frames=0, frame_timeout_s=0.5, **roots) as s:
        assert s.capture().shape == (240, 320, 3)
        assert s._source == str(dev / "video7")
        # unplug: the node disappears; replug: the sensor is video9 now
        (dev / "video7").unlink()
        shutil.rmtree(sys_root / "video7")
        shutil.rmtree(sys_root / "video8")
        (sys_root / "video9").mkdir()
        (sys_root / "video9" / "name").write_text("GelSight Mini R0B 28DJ-3ENE\n")
        (sys_root / "video9" / "index").write_text("0\n")
        shutil.copy(avi(10), dev / "video9")
        wait_until(lambda: s._reader.read_failures > 0, "the 10-frame file ran out")  # no new frames
        for _ in range(3):
            img = s.capture()
        assert s.reconnects == 1 and s._source == str(dev / "video9")
        assert img.shape == (240, 320, 3)
