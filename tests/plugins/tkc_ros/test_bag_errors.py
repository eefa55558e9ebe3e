"""Each way a bag can be wrong is one sentence (tkc: error: ...): no such topic (the topics are
listed), another message type, a truncated or corrupt bag, another sensor's geometry."""
from __future__ import annotations

import subprocess
import sys

import pytest

from tkc.errors import InputError
from tkc.testing import assert_says
from tkc_gelsight.replay import ReplaySensor

from .conftest import TOPIC, frames, storage_file, write_bag

TOPICS = ("/gelsight/image_raw (sensor_msgs/msg/Image, 2 messages), /notes (std_msgs/msg/String, 1 messages), "
          "/tf_pose (geometry_msgs/msg/PoseStamped, 2 messages)")


def first_capture(**kw):
    with ReplaySensor(**kw) as s:
        return s.capture()


@pytest.fixture
def bag(tmp_path):
    return write_bag(tmp_path / "bag", frames(2))


def test_a_wrong_topic_lists_the_bags_topics(bag):
    with pytest.raises(InputError) as e:
        first_capture(path=str(bag), topic="/digit/image")
    assert_says(e, value=str(bag), says=["has no topic '/digit/image'", f"its topics are: {TOPICS}"])


def test_a_topic_of_another_message_type_is_refused(bag):
    with pytest.raises(InputError) as e:
        first_capture(path=str(bag), topic="/tf_pose")
    assert_says(e, value=str(bag), allowed="sensor_msgs/msg/Image or sensor_msgs/msg/CompressedImage",
                says=["topic '/tf_pose'", "geometry_msgs/msg/PoseStamped", "not images",
                      "its image topics are: /gelsight/image_raw (sensor_msgs/msg/Image, 2 messages)"])


def test_two_image_topics_need_a_choice(tmp_path):
    from rosbags.rosbag2 import Writer
    from rosbags.typesys import Stores, get_typestore

    ts = get_typestore(Stores.ROS2_HUMBLE)
    with Writer(tmp_path / "two", version=8) as w:
        for t in ("/left/image_raw", "/right/image_raw"):
            w.add_connection(t, "sensor_msgs/msg/Image", typestore=ts)
    with pytest.raises(InputError) as e:
        first_capture(path=str(tmp_path / "two"))
    assert_says(e, key="sensor.topic", says=["has 2 image topics", "sensor.topic=TOPIC",
                                             "/left/image_raw (sensor_msgs/msg/Image, 0 messages)", "/right/image_raw"])


@pytest.mark.parametrize("storage", ["mcap", "sqlite3"])
def test_a_truncated_bag_is_one_sentence(tmp_path, storage):
    full = storage_file(write_bag(tmp_path / "bag", frames(4), storage=storage))
    cut = tmp_path / f"cut{full.suffix}"
    cut.write_bytes(full.read_bytes()[: full.stat().st_size // 2])
    with pytest.raises(InputError) as e:
        first_capture(path=str(cut), topic=TOPIC)
    msg = str(e.value)
    assert msg.startswith(f"bag {str(cut)!r} is truncated or corrupt (")
    assert msg.endswith("; re-record it" + (" or repair it with the mcap CLI: mcap recover IN.mcap -o OUT.mcap"
                                             if storage == "mcap" else ""))
    assert "\n" not in msg


def test_a_corrupt_message_is_named(tmp_path):
    """An Image whose data is shorter than its header says (a recorder's bug, a cut message)."""
    from rosbags.rosbag2 import Writer
    from rosbags.typesys import Stores, get_typestore

    from .conftest import image_msg

    ts = get_typestore(Stores.ROS2_HUMBLE)
    typ, msg = image_msg(ts, frames(1)[0], "rgb8", 5)
    msg.data = msg.data[:1000]
    with Writer(tmp_path / "b", version=8) as w:
        c = w.add_connection(TOPIC, typ, typestore=ts)
        w.write(c, 5, ts.serialize_cdr(msg, typ))
    with pytest.raises(InputError) as e:
        first_capture(path=str(tmp_path / "b"))
    assert_says(e, value=str(tmp_path / "b"), source=f"message 0 of '{TOPIC}'",
                says=["320x240 px rgb8 (step 960)", "holds 1000 bytes", "corrupt"])


def test_an_encoding_tkc_does_not_read_is_named(tmp_path):
    from rosbags.rosbag2 import Writer
    from rosbags.typesys import Stores, get_typestore

    from .conftest import image_msg

    ts = get_typestore(Stores.ROS2_HUMBLE)
    typ, msg = image_msg(ts, frames(1)[0], "rgb8", 5)
    msg.encoding = "16UC1"
    with Writer(tmp_path / "b", version=8) as w:
        c = w.add_connection(TOPIC, typ, typestore=ts)
        w.write(c, 5, ts.serialize_cdr(msg, typ))
    with pytest.raises(InputError) as e:
        first_capture(path=str(tmp_path / "b"))
    assert_says(e, value=str(tmp_path / "b"), source=f"message 0 of '{TOPIC}'",
                allowed="record rgb8, bgr8, mono8 (8 bits per channel) or a jpeg/png CompressedImage",
                says=["encoding '16UC1'", "is not read by tkc"])


@pytest.mark.parametrize("shape", [(400, 400), (120, 160), (480, 320)])
def test_images_of_another_sensors_geometry_are_refused(tmp_path, shape):
    h, w = shape
    bag = write_bag(tmp_path / "bag", frames(2, h=h, w=w))
    with pytest.raises(InputError) as e:
        first_capture(path=str(bag))
    assert_says(e, key="sensor.output_size", value=str(bag), source=f"message 0 of topic '{TOPIC}'",
                says=[f"holds {w}x{h} px images", "not the 320x240 px geometry", "another sensor or camera mode",
                      "replay them against a demonstration recorded with that sensor"])


def test_a_topic_without_a_bag_is_refused(tmp_path):
    (tmp_path / "pngs").mkdir()
    with pytest.raises(InputError) as e:
        first_capture(source=str(tmp_path / "pngs"), topic=TOPIC)
    assert_says(e, key="sensor.topic", value=str(tmp_path / "pngs"), says=["is set", "is not a ROS 2 bag"])


def test_the_cli_prints_the_sentence(tmp_path, bag, capsys):
    from tkc.cli import main

    rc = main(["run", "sensor=replay", f"sensor.path={bag}", "sensor.topic=/digit/image",
               f"hydra.run.dir={tmp_path / 'run'}"])
    assert rc == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err[-1] == f"tkc: error: bag {str(bag)!r} has no topic '/digit/image'; its topics are: {TOPICS}"


@pytest.mark.slow  # subprocess
def test_without_rosbags_a_bag_says_what_to_install(tmp_path, bag):
    code = ("import sys\n"
            "class Block:\n"
            "    def find_spec(self, name, path=None, target=None):\n"
            "        if name == 'rosbags' or name.startswith('rosbags.'): raise ImportError('no rosbags')\n"
            "sys.meta_path.insert(0, Block())\n"
            "from tkc.cli import main\n"
            f"sys.exit(main(['run', 'sensor=replay', 'sensor.path={bag}', 'hydra.run.dir=a']) * 10"
            f" + main(['run', 'record.bag=x.mcap', 'hydra.run.dir=b']))\n")
    p = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, capture_output=True, text=True, timeout=300)
    assert p.returncode == 22, p.stderr
    assert "Traceback" not in p.stderr
    want = ("tkc: error: ROS 2 bags need the rosbags library, which is not installed: pip install rosbags "
            "(tkc's \"ros\" extra: pip install '.[ros]')")
    assert [ln for ln in p.stderr.splitlines() if ln.startswith("tkc: error")] == [want, want]
    assert not (tmp_path / "b" / "iterations.jsonl").exists()
