"""tkc.runlog: the run folder the run log observer writes from a fake event stream."""
from __future__ import annotations

import json

import numpy as np

from tkc import events as ev
from tkc.runlog import RunLog, RunLogObserver, figure_path
from events_testing import fake_estimate, fake_iteration


_estimate, _iteration = fake_estimate, fake_iteration


def test_the_run_log_writes_the_demo_figures_and_records_of_the_events(tmp_path):
    from tkc.demo import Demonstration
    from tkc.geometry import SensorCalibration

    log = RunLogObserver(RunLog(tmp_path))
    img = np.full((48, 64, 3), 120, np.uint8)
    demo = Demonstration(image=img, keypoints_uv=np.array([[10.0, 20.0], [30.0, 40.0]]), gripper_width_mm=12.0,
                         calibration=SensorCalibration(image_size=(48, 64)), task="t")
    est = _estimate()
    recs = [{"iteration": 0, **est.record(), "image": figure_path("images", 0),
             "matches_figure": figure_path("matches", 0), "action": "shift", "command_sent": {"x_mm": -1.0}},
            {"iteration": 1, **est.record(), "image": figure_path("images", 1),
             "matches_figure": figure_path("matches", 1), "action": "stop"}]
    for e in [ev.Demonstration(demo),
              ev.Capture(0, img), ev.Estimated(0, img, est, img), _iteration(0, "shift", est, record=recs[0]),
              ev.Command(0, est.command, "full", recs[0]),
              ev.Capture(1, img), ev.Estimated(1, img, est, img), _iteration(1, "converged", est, record=recs[1]),
              ev.Result({"status": "converged"})]:
        log.handle(e)
    assert Demonstration.load(tmp_path / "demo").gripper_width_mm == 12.0
    lines = (tmp_path / "iterations.jsonl").read_text().splitlines()
    assert [json.loads(line) for line in lines] == [{"format": "tkc-iteration", "version": 1, **r} for r in recs]  # as sent
    for r in recs:
        assert (tmp_path / r["image"]).is_file() and (tmp_path / r["matches_figure"]).is_file()
    assert figure_path("images", 3) == "images/iter_003.png"
