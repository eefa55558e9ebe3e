"""tkc_gelsight.bag: image messages to BGR frames, what a bag path is, the geometry check and the
one-sentence errors (reading real bags end to end: tests/plugins/tkc_ros/test_bag_in.py, test_bag_errors.py)."""
from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import pytest
from tkc_gelsight.bag import (COMPRESSED, _storage, check_geometry, corrupt, describe_topics, is_bag, to_bgr)

from tkc.errors import InputError
from tkc.rosbag import IMAGE
from tkc.testing import assert_says


@pytest.fixture(scope="module")
def ts():
    pytest.importorskip("rosbags", reason="needs rosbags: pip install '.[ros]'")
    from tkc.rosbag import typestore

    return typestore()


def _header(ts):
    return ts.types["std_msgs/msg/Header"](stamp=ts.types["builtin_interfaces/msg/Time"](sec=0, nanosec=0), frame_id="gel")


def _image(ts, enc, pixels, step=None):
    h, w = pixels.shape[:2]
    ch = 1 if pixels.ndim == 2 else pixels.shape[2]
    step = step or w * ch
    rows = np.zeros((h, step), np.uint8)
    rows[:, : w * ch] = pixels.reshape(h, w * ch)
    return ts.types[IMAGE](header=_header(ts), height=h, width=w, encoding=enc, is_bigendian=0, step=step,
                           data=rows.ravel())


RGB = np.arange(2 * 3 * 3, dtype=np.uint8).reshape(2, 3, 3) * 10


def test_rgb8_and_bgr8_become_bgr(ts):
    assert np.array_equal(to_bgr(_image(ts, "rgb8", RGB), IMAGE, "m"), RGB[..., ::-1])
    assert np.array_equal(to_bgr(_image(ts, "bgr8", RGB), IMAGE, "m"), RGB)


def test_a_padded_row_step_is_ignored_and_alpha_dropped(ts):
    rgba = np.concatenate([RGB, np.full((2, 3, 1), 255, np.uint8)], -1)
    out = to_bgr(_image(ts, "rgba8", rgba, step=16), IMAGE, "m")
    assert out.shape == (2, 3, 3) and np.array_equal(out, RGB[..., ::-1])
    assert np.array_equal(to_bgr(_image(ts, "BGRA8", rgba), IMAGE, "m"), RGB)  # the encoding's case does not matter


def test_mono8_becomes_three_equal_channels(ts):
    grey = np.array([[0, 50, 100], [150, 200, 250]], np.uint8)
    out = to_bgr(_image(ts, "mono8", grey), IMAGE, "m")
    assert out.shape == (2, 3, 3) and all(np.array_equal(out[..., c], grey) for c in range(3))


def test_an_unread_encoding_and_a_short_message_are_one_sentence(ts):
    with pytest.raises(InputError) as e:
        to_bgr(_image(ts, "16UC1", RGB), IMAGE, "msg 3")
    assert_says(e, value="'16UC1'", source="msg 3", allowed="record rgb8, bgr8, mono8", says="is not read by tkc")
    m = _image(ts, "rgb8", RGB)
    m.data = m.data[:5]
    with pytest.raises(InputError) as e:
        to_bgr(m, IMAGE, "msg 3")
    assert_says(e, source="msg 3", says=["3x2 px rgb8 (step 9)", "holds 5 bytes", "corrupt"])


def test_a_compressed_png_decodes_and_garbage_is_one_sentence(ts):
    ok, png = cv2.imencode(".png", RGB)
    msg = ts.types[COMPRESSED](header=_header(ts), format="png", data=np.frombuffer(png.tobytes(), np.uint8))
    assert np.array_equal(to_bgr(msg, COMPRESSED, "m"), RGB)
    bad = ts.types[COMPRESSED](header=_header(ts), format="jpeg", data=np.zeros(10, np.uint8))
    with pytest.raises(InputError) as e:
        to_bgr(bad, COMPRESSED, "m")
    assert_says(e, source="m: ", says=["CompressedImage (format 'jpeg')", "could not be decoded"])


def test_what_is_a_bag(tmp_path):
    (tmp_path / "a").mkdir()
    (tmp_path / "a" / "metadata.yaml").write_text("x")
    (tmp_path / "b").mkdir()
    (tmp_path / "b" / "run.mcap").write_bytes(b"")
    (tmp_path / "c").mkdir()
    (tmp_path / "c" / "000.png").write_bytes(b"")
    assert is_bag(tmp_path / "a") and is_bag(tmp_path / "b") and not is_bag(tmp_path / "c")
    assert is_bag(tmp_path / "x.db3") and is_bag(tmp_path / "X.MCAP") and not is_bag(tmp_path / "x.avi")


def test_a_folder_without_metadata_opens_its_only_storage_file(tmp_path):
    (tmp_path / "run.mcap").write_bytes(b"")
    assert _storage(tmp_path) == tmp_path / "run.mcap"
    (tmp_path / "two.db3").write_bytes(b"")
    with pytest.raises(InputError) as e:
        _storage(tmp_path)
    assert_says(e, says=["no metadata.yaml", "2 storage files", "give one .mcap or .db3 file"])


def test_the_corrupt_sentence_suggests_mcap_recover_for_mcap_only():
    e = corrupt(Path("r.mcap"), ValueError("bad magic.\nmore"), " at message 4")
    assert str(e) == ("bag 'r.mcap' is truncated or corrupt at message 4 (bad magic); re-record it or repair it "
                      "with the mcap CLI: mcap recover IN.mcap -o OUT.mcap")
    assert str(corrupt(Path("r.db3"), OSError(""))) == "bag 'r.db3' is truncated or corrupt (OSError); re-record it"


def test_describe_topics_lists_them_sorted():
    assert describe_topics({"/b": (IMAGE, 3), "/a": ("std_msgs/msg/String", 1)}) == (
        "/a (std_msgs/msg/String, 1 messages), /b (sensor_msgs/msg/Image, 3 messages)")
    assert describe_topics({}) == "none"


@pytest.mark.parametrize("shape", [(240, 320, 3), (616, 820, 3), (480, 640, 3)])
def test_frames_of_the_sensors_geometry_or_larger_pass(shape):
    check_geometry(shape, (240, 320), None if shape[0] == 616 else 0.0, "bag 'b'")


@pytest.mark.parametrize("shape", [(120, 160, 3), (240, 240, 3)])
def test_smaller_frames_or_another_aspect_are_refused(shape):
    with pytest.raises(InputError) as e:
        check_geometry(shape, (240, 320), 0.0, "bag 'b'")
    assert_says(e, source="bag 'b'", says=[f"{shape[1]}x{shape[0]} px images", "not the 320x240 px geometry"])
