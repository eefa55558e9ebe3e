"""Real rosbag2 bags written with the rosbags library, as a ROS 2 recorder would write them."""
from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import pytest

NEEDS = "pip install '.[ros]'"
TOPIC = "/gelsight/image_raw"


def frames(n: int = 3, h: int = 240, w: int = 320, seed: int = 0) -> list[np.ndarray]:
    """``n`` distinct uint8 RGB images (textured, so that a wrong channel order or row shows)."""
    rng = np.random.default_rng(seed)
    base = cv2.GaussianBlur(rng.integers(0, 256, (h, w, 3), dtype=np.uint8), (5, 5), 0)
    return [np.ascontiguousarray(np.roll(base, 3 * i, axis=1)) for i in range(n)]


def image_msg(ts, rgb: np.ndarray, encoding: str, ns: int):
    """A sensor_msgs Image (rgb8, bgr8, mono8) or CompressedImage (jpeg, png) of an RGB image."""
    t = ts.types
    hdr = t["std_msgs/msg/Header"](stamp=t["builtin_interfaces/msg/Time"](sec=ns // 10**9, nanosec=ns % 10**9),
                                   frame_id="gelsight")
    if encoding in ("jpeg", "png"):
        ok, buf = cv2.imencode(f".{'jpg' if encoding == 'jpeg' else 'png'}", cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR))
        assert ok
        return "sensor_msgs/msg/CompressedImage", t["sensor_msgs/msg/CompressedImage"](
            header=hdr, format=encoding, data=np.frombuffer(buf.tobytes(), np.uint8))
    px = {"rgb8": rgb, "bgr8": rgb[..., ::-1], "mono8": cv2.cvtColor(rgb, cv2.COLOR_RGB2GRAY)[..., None]}[encoding]
    px = np.ascontiguousarray(px)
    h, w, c = px.shape
    return "sensor_msgs/msg/Image", t["sensor_msgs/msg/Image"](
        header=hdr, height=h, width=w, encoding=encoding, is_bigendian=0, step=w * c, data=px.reshape(-1))


def write_bag(path: Path, images: list[np.ndarray], encoding: str = "rgb8", storage: str = "mcap",
              topic: str = TOPIC, extra: bool = True) -> Path:
    """A rosbag2 folder with ``images`` on ``topic`` (and, with ``extra``, a pose and a string
    topic, as a real recording has); returns the folder."""
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.typesys import Stores, get_typestore

    ts = get_typestore(Stores.ROS2_HUMBLE)
    plugin = {"mcap": StoragePlugin.MCAP, "sqlite3": StoragePlugin.SQLITE3}[storage]
    with Writer(path, version=8, storage_plugin=plugin) as w:
        typ = image_msg(ts, images[0], encoding, 0)[0]
        conn = w.add_connection(topic, typ, typestore=ts)
        if extra:
            pose = w.add_connection("/tf_pose", "geometry_msgs/msg/PoseStamped", typestore=ts)
            note = w.add_connection("/notes", "std_msgs/msg/String", typestore=ts)
            w.write(note, 1, ts.serialize_cdr(ts.types["std_msgs/msg/String"](data="start"), "std_msgs/msg/String"))
        for i, img in enumerate(images):
            ns = 1_700_000_000_000_000_000 + i * 33_000_000
            typ, msg = image_msg(ts, img, encoding, ns)
            w.write(conn, ns, ts.serialize_cdr(msg, typ))
            if extra:
                t = ts.types
                p = t["geometry_msgs/msg/PoseStamped"](
                    header=t["std_msgs/msg/Header"](stamp=t["builtin_interfaces/msg/Time"](sec=1, nanosec=0), frame_id="w"),
                    pose=t["geometry_msgs/msg/Pose"](position=t["geometry_msgs/msg/Point"](x=0.0, y=0.0, z=0.0),
                                                     orientation=t["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=0.0, w=1.0)))
                w.write(pose, ns + 1, ts.serialize_cdr(p, "geometry_msgs/msg/PoseStamped"))
    return path


def storage_file(bag: Path) -> Path:
    """The one storage file of a rosbag2 folder (``NAME.mcap`` or ``NAME.db3``)."""
    (f,) = [p for p in bag.iterdir() if p.suffix in (".mcap", ".db3")]
    return f


@pytest.fixture(autouse=True)
def _rosbags():
    pytest.importorskip("rosbags", reason=NEEDS)
