import json
import threading
import time
import urllib.error
import urllib.request

import numpy as np
import pytest

from tkc.errors import InputError
from tkc_hwtools.clickui import collect_clicks


def _post(url, data):
    req = urllib.request.Request(url + "keypoints", data=json.dumps(data).encode(),
                                 headers={"Content-Type": "application/json"})
    return urllib.request.urlopen(req, timeout=5)


def test_click_page_serves_the_image_and_returns_posted_keypoints():
    img = np.zeros((24, 32, 3), np.uint8)
    urls, out = [], {}

    def run():
        out["kp"] = collect_clicks(img, k=2, timeout_s=20, echo=lambda s: urls.append(s.split()[1]))

    t = threading.Thread(target=run)
    t.start()
    while not urls:
        time.sleep(0.01)
    url = urls[0]
    assert url.startswith("http://127.0.0.1:")
    page = urllib.request.urlopen(url, timeout=5).read().decode()
    assert "data:image/png;base64," in page and "click 2 keypoints" in page.lower()
    with pytest.raises(urllib.error.HTTPError):
        _post(url, {"keypoints": [[1, 2]]})  # one point: refused, still waiting
    with pytest.raises(urllib.error.HTTPError):
        _post(url, {"keypoints": [[1, 2], [40, 2]]})  # outside the 32x24 image
    assert _post(url, {"keypoints": [[1.5, 2], [30, 20]]}).status == 200
    t.join(10)
    assert out["kp"].tolist() == [[1.5, 2.0], [30.0, 20.0]]


def test_click_page_times_out_with_a_clear_sentence():
    with pytest.raises(InputError, match="no keypoints were clicked within 0.2 s"):
        collect_clicks(np.zeros((8, 8, 3), np.uint8), k=1, timeout_s=0.2, echo=lambda s: None)
