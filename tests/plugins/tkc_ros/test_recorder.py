"""tkc_ros.recorder: the bag recorder fed a short event stream directly (no run), read back with rosbags
alone; a whole run's bag is test_bag_out.py's."""
from __future__ import annotations

import json
import math

import numpy as np
import pytest
from tkc_ros.recorder import TOPICS, BagRecorder, _finite

from tkc import events as ev
from tkc.errors import ConfigError
from tkc.testing import assert_says
from tkc.types import Estimate, Matches, Pose2D

from .test_bag_out import pixels, planar, read_bag


def _estimate(x=1.0, z=-0.5, th=2.0):
    m = Matches(goal_uv=np.array([[10.0, 20.0]]), current_uv=np.array([[12.0, 21.0]]), scores=np.array([0.9]))
    return Estimate.of(Pose2D(x, z, th).inverse(), "full", matches=m, residual_mm=0.01)


def test_finite_makes_payloads_json_safe():
    assert _finite({"a": float("nan"), 1: [np.float32(0.5), (math.inf, np.int64(3))]}) == {"a": None, "1": [0.5, [None, 3]]}


def test_an_event_stream_becomes_one_message_per_event_on_its_topic(tmp_path, capsys):
    bag = tmp_path / "RUN.mcap"
    rec = BagRecorder(str(bag))
    assert capsys.readouterr().err.strip() == f"record: ROS 2 bag -> {bag}"
    img = np.random.default_rng(0).integers(0, 256, (6, 8, 3), dtype=np.uint8)
    est = _estimate()
    truth = Pose2D(1.1, -0.4, 2.0)
    for e in [ev.Capture(0, img), ev.Estimated(0, img, est, img, truth),
              ev.Iteration(0, est, {"action": "shift"}, "shift", truth, "full", None),
              ev.Command(0, est.command, "full"), ev.Refusal(1, "a step of 9 mm exceeds safety.max_step_mm"),
              ev.Result({"status": "refused", "residual": float("nan")})]:
        rec.handle(e)
    rec.close()
    rec.close()  # closing twice is harmless
    assert bag.is_file() and not (tmp_path / "RUN.mcap.partial").exists()
    msgs, types = read_bag(bag)
    assert types == {t: typ for t, typ in TOPICS.items()}  # every topic declared, even the unused goal image
    assert np.array_equal(pixels(msgs["/tkc/image"][0][1]), img)
    d = est.displacement
    assert planar(msgs["/tkc/estimate"][0][1]) == pytest.approx((d.x_mm, d.z_mm, d.theta_deg), abs=1e-9)
    assert planar(msgs["/tkc/true_offset"][0][1]) == pytest.approx((1.1, -0.4, 2.0), abs=1e-9)
    c = est.command
    assert planar(msgs["/tkc/command"][0][1]) == pytest.approx((c.x_mm, c.z_mm, c.theta_deg), abs=1e-9)
    status = [json.loads(m.data) for _, m in msgs["/tkc/status"]]
    assert [s["event"] for s in status] == ["iteration", "refusal", "result"]
    assert status[0]["outcome"] == "shift" and status[0]["action"] == "shift" and status[0]["norm_mm"] == pytest.approx(d.norm_mm)
    assert status[1] == {"event": "refusal", "iteration": 1, "reason": "a step of 9 mm exceeds safety.max_step_mm"}
    assert status[2] == {"event": "result", "format": "tkc-run", "version": 1, "status": "refused", "residual": None}
    stamps = [ns for topic in msgs.values() for ns, _ in topic]
    assert msgs["/tkc/estimate"][0][0] == msgs["/tkc/true_offset"][0][0]  # an estimate and its truth: one instant
    assert len(set(stamps)) == len(stamps) - 1  # every other message at its own, increasing time
    assert rec.counts["/tkc/status"] == 3 and rec.counts["/tkc/goal/image"] == 0


def test_a_folder_path_is_a_rosbag2_folder(tmp_path):
    rec = BagRecorder(str(tmp_path / "bagdir"))
    rec.close()
    assert (tmp_path / "bagdir" / "metadata.yaml").is_file()


def test_a_left_over_partial_folder_is_refused(tmp_path):
    (tmp_path / "RUN.mcap.partial").mkdir()
    with pytest.raises(ConfigError) as e:
        BagRecorder(str(tmp_path / "RUN.mcap"))
    assert_says(e, key="record.bag", value=str(tmp_path / "RUN.mcap.partial"), says=["already exists", "give a new path"])
