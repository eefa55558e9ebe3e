import numpy as np
import pytest

from tkc.errors import ConfigError
from tkc_gelsight.frames import check_crop, check_size, process_frame


def test_vendor_crop_resize_and_rgb_at_full_resolution():
    h, w = 2464, 3280
    bgr = np.zeros((h, w, 3), np.uint8)
    dy, dx = round(h * 0.15), round(w * 0.15)
    bgr[dy : h - dy, dx : w - dx] = (10, 20, 250)  # red in BGR
    out = process_frame(bgr)
    assert out.shape == (240, 320, 3) and out.dtype == np.uint8
    # the whole border is cropped away: every pixel is the inner colour, as RGB
    assert np.all(out[..., 0] == 250) and np.all(out[..., 2] == 10)


def test_crop_fraction_removes_that_much_of_each_border():
    bgr = np.zeros((100, 200, 3), np.uint8)
    bgr[:, :20] = 255  # leftmost 10 %
    assert process_frame(bgr, crop=0.1, output_size=(80, 160)).max() == 0
    assert process_frame(bgr, crop=0.0, output_size=(100, 200))[:, :20].min() == 255


def test_bad_crop_and_size_are_config_errors():
    with pytest.raises(ConfigError, match="0.15"):
        check_crop(0.6)
    with pytest.raises(ConfigError, match="height, width"):
        check_size("big")
