"""record.bag=PATH: a run written as a ROS 2 bag, read back with rosbags alone (no tkc code)."""
from __future__ import annotations

import json
import math

import cv2
import numpy as np
import pytest

NEEDS = "pip install '.[ros]'"


def read_bag(path):
    """topic -> [(timestamp, message)], msgtype per topic: rosbags only, as any ROS 2 tool reads it."""
    from pathlib import Path

    from rosbags.highlevel import AnyReader

    out, types = {}, {}
    with AnyReader([Path(path)]) as r:  # the bag's own embedded message definitions
        for c in r.connections:
            types[c.topic] = c.msgtype
        for c, ns, raw in r.messages():
            out.setdefault(c.topic, []).append((ns, r.deserialize(raw, c.msgtype)))
    return out, types


def pixels(msg):
    assert msg.encoding == "rgb8" and msg.step == 3 * msg.width
    return np.asarray(msg.data, np.uint8).reshape(msg.height, msg.width, 3)


def planar(msg):
    """(x_mm, z_mm, theta_deg) of a PoseStamped in tkc's gripper frame (docs/ros.md)."""
    p, q = msg.pose.position, msg.pose.orientation
    assert p.y == 0.0 and q.x == 0.0 and q.z == 0.0
    return p.x * 1000.0, p.z * 1000.0, math.degrees(2 * math.atan2(-q.y, q.w))


def run(tmp_path, *overrides):
    from tkc import loop
    from tkc_testing import compose

    return loop.run(compose(["task=gear", "seed=0", *overrides]), tmp_path / "run")


@pytest.mark.slow  # a closed loop
def test_a_run_bag_holds_every_image_estimate_command_and_the_status(tmp_path):
    pytest.importorskip("rosbags", reason=NEEDS)
    bag = tmp_path / "out" / "RUN.mcap"
    s = run(tmp_path, f"record.bag={bag}")
    assert bag.is_file() and not (tmp_path / "out" / "RUN.mcap.partial").exists()
    msgs, types = read_bag(bag)
    assert types == {"/tkc/goal/image": "sensor_msgs/msg/Image", "/tkc/image": "sensor_msgs/msg/Image",
                     "/tkc/estimate": "geometry_msgs/msg/PoseStamped", "/tkc/true_offset": "geometry_msgs/msg/PoseStamped",
                     "/tkc/command": "geometry_msgs/msg/PoseStamped", "/tkc/status": "std_msgs/msg/String"}
    records = [json.loads(x) for x in (tmp_path / "run" / "iterations.jsonl").read_text().splitlines()]
    n = s["iterations"]
    assert n == len(records) >= 2
    # every current image, exactly the run folder's
    assert len(msgs["/tkc/image"]) == n
    for (_, m), r in zip(msgs["/tkc/image"], records):
        want = cv2.cvtColor(cv2.imread(str(tmp_path / "run" / r["image"])), cv2.COLOR_BGR2RGB)
        np.testing.assert_array_equal(pixels(m), want)
        assert m.header.frame_id == "tkc_sensor"
    goal = cv2.cvtColor(cv2.imread(str(tmp_path / "run" / "demo" / "goal.png")), cv2.COLOR_BGR2RGB)
    np.testing.assert_array_equal(pixels(msgs["/tkc/goal/image"][0][1]), goal)
    # every estimate (dP), in metres in the gripper frame; the truth of the simulator beside it
    assert len(msgs["/tkc/estimate"]) == len(msgs["/tkc/true_offset"]) == n
    for (_, m), r in zip(msgs["/tkc/estimate"], records):
        assert m.header.frame_id == "tkc_gripper"
        d = r["displacement"]
        assert planar(m) == pytest.approx((d["x_mm"], d["z_mm"], d["theta_deg"]), abs=1e-3)
    for (_, m), r in zip(msgs["/tkc/true_offset"], records):
        t = r["true_offset"]
        assert planar(m) == pytest.approx((t["x_mm"], t["z_mm"], t["theta_deg"]), abs=1e-3)
    shifts = [r for r in records if r["action"] == "shift"]
    assert len(msgs["/tkc/command"]) == len(shifts) >= 1
    for (_, m), r in zip(msgs["/tkc/command"], shifts):
        c = r["command_sent"]
        assert planar(m) == pytest.approx((c["x_mm"], c["z_mm"], c["theta_deg"]), abs=1e-3)
    status = [json.loads(m.data) for _, m in msgs["/tkc/status"]]
    assert [x["event"] for x in status] == ["demonstration", *["iteration"] * n, "result"]
    assert [x["action"] for x in status[1:-1]] == [r["action"] for r in records]
    assert status[-1]["status"] == "converged" and status[-1]["success"] is True
    for topic, rows in msgs.items():  # wall-clock nanoseconds, increasing along each topic
        stamps = [ns for ns, _ in rows]
        assert stamps == sorted(set(stamps)) and stamps[0] > 1.6e18, topic


@pytest.mark.slow  # a closed loop
def test_a_bag_folder_is_a_rosbag2_bag_with_metadata(tmp_path):
    pytest.importorskip("rosbags", reason=NEEDS)
    bag = tmp_path / "runbag"
    s = run(tmp_path, f"record.bag={bag}", "loop.max_iters=1")
    assert (bag / "metadata.yaml").is_file() and (bag / "runbag.mcap").is_file()
    msgs, _ = read_bag(bag)
    assert len(msgs["/tkc/image"]) == s["iterations"] == 1


@pytest.mark.slow  # a closed loop
def test_a_refused_step_is_in_the_bag_with_its_reason(tmp_path):
    pytest.importorskip("rosbags", reason=NEEDS)
    from tkc.errors import SafetyError

    bag = tmp_path / "r.mcap"
    with pytest.raises(SafetyError):
        run(tmp_path, f"record.bag={bag}", "safety.max_step_mm=0.5")
    msgs, _ = read_bag(bag)  # finished although the run stopped with an error
    status = [json.loads(m.data) for _, m in msgs["/tkc/status"]]
    refusal = [x for x in status if x["event"] == "refusal"]
    assert len(refusal) == 1 and "max_step_mm" in refusal[0]["reason"]
    assert status[-1]["event"] == "result" and status[-1]["status"] == "refused"
    assert "/tkc/command" not in msgs


def test_an_existing_bag_is_refused_before_the_run_starts(tmp_path, capsys):
    pytest.importorskip("rosbags", reason=NEEDS)
    from tkc.cli import main

    (tmp_path / "RUN.mcap").write_bytes(b"an earlier run")
    rc = main(["run", f"record.bag={tmp_path / 'RUN.mcap'}", f"hydra.run.dir={tmp_path / 'run'}"])
    assert rc == 2
    err = capsys.readouterr().err.strip().splitlines()[-1]
    assert err == (f"tkc: error: record.bag {str(tmp_path / 'RUN.mcap')!r} already exists; give a new path "
                   f"(a bag is never overwritten)")
    assert not (tmp_path / "run" / "iterations.jsonl").exists()
    assert (tmp_path / "RUN.mcap").read_bytes() == b"an earlier run"


def test_a_bag_path_that_cannot_be_created_is_one_sentence(tmp_path):
    pytest.importorskip("rosbags", reason=NEEDS)
    from tkc.errors import ConfigError
    from tkc_ros.recorder import BagRecorder

    (tmp_path / "f").write_text("a file")
    from tkc.testing import assert_says

    with pytest.raises(ConfigError) as e:
        BagRecorder(str(tmp_path / "f" / "x.mcap"))
    assert_says(e, key="record.bag", value=str(tmp_path / "f" / "x.mcap"), says=["cannot be written (", "give a writable path"])
