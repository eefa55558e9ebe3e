"""tkc_ros.messages: an in-plane pose through a geometry_msgs PoseStamped and back."""
from __future__ import annotations

import pytest

from tkc.types import Pose2D

pytest.importorskip("rosbags", reason="pip install '.[ros]'")


def test_a_pose_survives_the_message_with_its_angle_wrapped():
    from tkc_ros.messages import pose2d_of, pose_msg

    back = pose2d_of(pose_msg(Pose2D(1.25, -3.5, 30.0), ns=5))
    assert back.x_mm == pytest.approx(1.25) and back.z_mm == pytest.approx(-3.5) and back.theta_deg == pytest.approx(30.0)
    assert pose2d_of(pose_msg(Pose2D(0.0, 0.0, 190.0), ns=0)).theta_deg == pytest.approx(-170.0)
    msg = pose_msg(Pose2D(2.0, 1.0, 0.0), ns=3 * 10**9 + 7, frame_id="gripper")
    assert msg.pose.position.x == pytest.approx(0.002) and msg.pose.position.z == pytest.approx(0.001)
    assert msg.header.frame_id == "gripper" and (msg.header.stamp.sec, msg.header.stamp.nanosec) == (3, 7)
