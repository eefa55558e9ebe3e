"""tkc_gelsight.replay: the replay sensor on a video and on a folder of frames (moved from test_capture.py;
bags: tests/plugins/tkc_ros/test_bag_in.py and test_bag_errors.py)."""
import pytest

from tkc.demo import write_image
from tkc.errors import InputError
from tkc_gelsight.replay import ReplaySensor

from .conftest import frame_index, make_frame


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
