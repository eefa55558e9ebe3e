"""tkc values -> ROS 2 messages: images (sensor_msgs) and in-plane poses (geometry_msgs).

The pose of a :class:`tkc.types.Pose2D` ``(x_mm, z_mm, theta_deg)`` in the gripper frame
:data:`FRAME_ID` is a ``geometry_msgs/msg/Pose``: position ``(x_mm, 0, z_mm) / 1000`` metres and
an orientation of ``theta_deg`` about the sensor normal ``n = x × z`` (= -y of the right-handed
frame whose x and z are tkc's gripper axes): a positive theta turns +x towards +z, as in tkc.
"""
from __future__ import annotations

import math
from typing import Any

import numpy as np

from tkc.geometry import wrap_deg
from tkc.rosbag import IMAGE, require_rosbags, typestore  # noqa: F401 (require_rosbags: the recorder calls m.require_rosbags)
from tkc.types import Pose2D

#: the frame of every pose tkc writes: the gripper frame of docs/conventions.md (x, z in the sensor plane)
FRAME_ID = "tkc_gripper"


def stamp(ns: int) -> Any:
    """A ``builtin_interfaces/msg/Time`` of nanoseconds since the epoch."""
    ts = typestore()
    return ts.types["builtin_interfaces/msg/Time"](sec=int(ns // 1_000_000_000), nanosec=int(ns % 1_000_000_000))


def header(ns: int, frame_id: str = FRAME_ID) -> Any:
    return typestore().types["std_msgs/msg/Header"](stamp=stamp(ns), frame_id=frame_id)


def image_msg(rgb: np.ndarray, ns: int, frame_id: str = "tkc_sensor") -> Any:
    """An ``rgb8`` ``sensor_msgs/msg/Image`` of a uint8 ``[H, W, 3]`` RGB image."""
    rgb = np.ascontiguousarray(rgb, dtype=np.uint8)
    h, w = rgb.shape[:2]
    return typestore().types[IMAGE](header=header(ns, frame_id), height=h, width=w, encoding="rgb8",
                                    is_bigendian=0, step=w * 3, data=rgb.reshape(-1))


def pose_msg(p: Pose2D, ns: int, frame_id: str = FRAME_ID) -> Any:
    """A ``geometry_msgs/msg/PoseStamped`` of an in-plane pose (mm, deg -> m, quaternion)."""
    t = typestore().types
    half = math.radians(p.theta_deg) / 2.0
    pose = t["geometry_msgs/msg/Pose"](
        position=t["geometry_msgs/msg/Point"](x=p.x_mm / 1000.0, y=0.0, z=p.z_mm / 1000.0),
        orientation=t["geometry_msgs/msg/Quaternion"](x=0.0, y=-math.sin(half), z=0.0, w=math.cos(half)))
    return t["geometry_msgs/msg/PoseStamped"](header=header(ns, frame_id), pose=pose)


def pose2d_of(msg: Any) -> Pose2D:
    """The in-plane pose (mm, mm, deg) of a ``geometry_msgs/msg/PoseStamped`` written by :func:`pose_msg`."""
    q, pos = msg.pose.orientation, msg.pose.position
    theta = math.degrees(2.0 * math.atan2(-q.y, q.w))
    return Pose2D(pos.x * 1000.0, pos.z * 1000.0, float(wrap_deg(theta)))


def string_msg(text: str) -> Any:
    return typestore().types["std_msgs/msg/String"](data=text)
