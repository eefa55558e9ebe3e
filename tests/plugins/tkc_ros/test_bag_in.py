"""sensor=replay on real rosbag2 bags (written with rosbags, as a ROS 2 recorder writes them):
the same pixels, and the same estimates, as the PNG replay of the same frames."""
from __future__ import annotations

import json

import cv2
import numpy as np
import pytest

from tkc.errors import InputError
from tkc_gelsight.replay import ReplaySensor

from .conftest import TOPIC, frames, storage_file, write_bag


def png_folder(root, images):
    root.mkdir()
    for i, img in enumerate(images):
        cv2.imwrite(str(root / f"{i:03d}.png"), cv2.cvtColor(img, cv2.COLOR_RGB2BGR))
    return root


def replay_all(n, **kw):
    with ReplaySensor(**kw) as s:
        return [s.capture() for _ in range(n)]


@pytest.mark.parametrize("storage", ["mcap", "sqlite3"])
@pytest.mark.parametrize("encoding", ["rgb8", "bgr8", "mono8", "png", "jpeg"])
def test_a_bag_replays_the_pixels_the_png_replay_delivers(tmp_path, storage, encoding):
    imgs = frames(3)
    bag = write_bag(tmp_path / "bag", imgs, encoding=encoding, storage=storage)
    if encoding == "mono8":  # the PNG of what a mono camera saw
        imgs = [cv2.cvtColor(cv2.cvtColor(i, cv2.COLOR_RGB2GRAY), cv2.COLOR_GRAY2RGB) for i in imgs]
    if encoding == "jpeg":  # the PNG replay of the decoded JPEG frames
        imgs = [cv2.cvtColor(cv2.imdecode(cv2.imencode(".jpg", cv2.cvtColor(i, cv2.COLOR_RGB2BGR))[1], 1),
                             cv2.COLOR_BGR2RGB) for i in imgs]
    want = replay_all(3, source=str(png_folder(tmp_path / "png", imgs)))
    got = replay_all(3, path=str(bag), topic=TOPIC)
    for g, w in zip(got, want):
        assert g.shape == (240, 320, 3) and g.dtype == np.uint8
        np.testing.assert_array_equal(g, w)
    if encoding in ("rgb8", "bgr8", "png"):  # lossless: exactly the recorded images
        np.testing.assert_array_equal(got[1], frames(3)[1])


def test_raw_camera_frames_in_a_bag_get_the_vendor_crop_and_resize(tmp_path):
    imgs = frames(2, h=480, w=640)
    bag = write_bag(tmp_path / "bag", imgs)
    got = replay_all(2, path=str(bag))  # the only image topic: no sensor.topic needed
    want = replay_all(2, source=str(png_folder(tmp_path / "png", imgs)))
    assert got[0].shape == (240, 320, 3)
    for g, w in zip(got, want):
        np.testing.assert_array_equal(g, w)


def test_the_storage_file_alone_and_the_folder_replay_alike(tmp_path):
    imgs = frames(2)
    bag = write_bag(tmp_path / "bag", imgs)
    for path in (bag, storage_file(bag)):
        np.testing.assert_array_equal(replay_all(1, path=str(path))[0], imgs[0])
    np.testing.assert_array_equal(replay_all(1, source=str(bag))[0], imgs[0])  # sensor.source works too


def test_the_bag_loops_or_ends_with_a_sentence(tmp_path):
    imgs = frames(2)
    bag = write_bag(tmp_path / "bag", imgs)
    got = replay_all(5, path=str(bag))
    np.testing.assert_array_equal(got[2], imgs[0])
    np.testing.assert_array_equal(got[4], imgs[0])
    with ReplaySensor(path=str(bag), loop=False) as s:
        s.capture(), s.capture()
        with pytest.raises(InputError, match="has no more frames"):
            s.capture()


@pytest.mark.slow  # three closed loops
def test_a_recorded_bag_gives_the_same_estimates_as_the_png_replay_of_its_frames(tmp_path):
    from tkc import loop
    from tkc_testing import compose

    loop.run(compose(["task=gear", "loop.max_iters=1"]), tmp_path / "sim")  # a demonstration with a background
    demo = tmp_path / "sim" / "demo"
    goal = cv2.cvtColor(cv2.imread(str(demo / "goal.png")), cv2.COLOR_BGR2RGB)
    open_frame = cv2.cvtColor(cv2.imread(str(demo / "background.png")), cv2.COLOR_BGR2RGB)
    # the loop's captures: open fingers, a grasp seen 3 px off, open fingers, a grasp 2 px off the other way
    shots = [open_frame, np.roll(goal, 3, axis=1), open_frame, np.roll(goal, -2, axis=0)]
    bag = write_bag(tmp_path / "bag", shots)
    common = ["sensor=replay", "robot=sim", f"task.demo={demo}", "loop.max_iters=2", "loop.tau_mm=0.001"]
    runs = {"png": [f"sensor.source={png_folder(tmp_path / 'png', shots)}"],
            "bag": [f"sensor.path={bag}", f"sensor.topic={TOPIC}"]}
    recs = {}
    for name, extra in runs.items():
        loop.run(compose([*common, *extra]), tmp_path / name)
        recs[name] = [json.loads(x) for x in (tmp_path / name / "iterations.jsonl").read_text().splitlines()]
    assert len(recs["png"]) == len(recs["bag"]) == 2
    for a, b in zip(recs["png"], recs["bag"]):
        assert a["displacement"] == b["displacement"]
        assert a["scores"] == b["scores"] and a["action"] == b["action"]
    assert abs(recs["bag"][0]["displacement"]["x_mm"]) > 0.1  # a real estimate, not a zero
