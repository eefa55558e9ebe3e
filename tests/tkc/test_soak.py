"""Soak (slow): 1000 offline-eval trials and a 300-iteration closed loop against the replay sensor
and the simulated robot, in one process; resident memory and open file descriptors are measured
after a warm-up and at the end.

Bounds: at most RSS_BOUND_MB more resident memory and FD_BOUND more open file descriptors at the
end than after the warm-up (a leak of one image per iteration would add > 200 MB here, one file
handle per iteration 300 descriptors)."""
from __future__ import annotations

import json
import os
from pathlib import Path

import cv2
import numpy as np
import pytest
from fault_helpers import assert_files_parse, run_tkc_inprocess as tkc

from tkc.demo import Demonstration
from tkc.eval.dataset import write_dataset
from tkc.types import Pose2D

RSS_BOUND_MB = 150
FD_BOUND = 8

pytestmark = pytest.mark.slow


def rss_mb() -> float:
    for line in Path("/proc/self/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1]) / 1024
    raise AssertionError("no VmRSS")  # pragma: no cover


def open_fds() -> int:
    return len(os.listdir("/proc/self/fd"))


@pytest.fixture(scope="module")
def good(tmp_path_factory):
    root = tmp_path_factory.mktemp("soak")
    rc, _, err = tkc(["run", "task=gear", "loop.max_iters=2", f"hydra.run.dir={root / 'good'}"])
    assert rc == 0, err
    return root / "good"


def test_300_iteration_loop_on_the_replay_sensor(tmp_path, good):
    goal = cv2.imread(str(good / "demo" / "goal.png"))
    frames = tmp_path / "frames"
    frames.mkdir()
    # the object seen 2 px to one side, then the other: every estimate is a small confident step
    # that never converges (tau below it) and never accumulates (the steps cancel); before each
    # grasp the loop captures a no-contact frame with the fingers open: the background
    open_frame = cv2.imread(str(good / "demo" / "background.png"))
    cv2.imwrite(str(frames / "0_open.png"), open_frame)
    cv2.imwrite(str(frames / "1_a.png"), np.roll(goal, 2, axis=1))
    cv2.imwrite(str(frames / "2_open.png"), open_frame)
    cv2.imwrite(str(frames / "3_b.png"), np.roll(goal, -2, axis=1))
    args = ["run", "sensor=replay", f"sensor.source={frames}", "robot=sim", f"task.demo={good / 'demo'}",
            "loop.tau_mm=0.001", "loop.tau_deg=0.001"]
    rc, _, err = tkc([*args, "loop.max_iters=20", f"hydra.run.dir={tmp_path / 'warm'}"])  # warm-up
    assert rc == 0, err
    assert json.loads((tmp_path / "warm" / "summary.json").read_text())["iterations"] == 20
    rss0, fd0 = rss_mb(), open_fds()
    run = tmp_path / "soak"
    rc, _, err = tkc([*args, "loop.max_iters=300", f"hydra.run.dir={run}"])
    assert rc == 0, err
    s = json.loads((run / "summary.json").read_text())
    assert s["status"] == "max_iters" and s["iterations"] == 300
    assert len((run / "iterations.jsonl").read_text().splitlines()) == 300
    rss1, fd1 = rss_mb(), open_fds()
    print(f"300-iteration loop: RSS {rss0:.0f} -> {rss1:.0f} MB, open fds {fd0} -> {fd1}")
    assert rss1 - rss0 < RSS_BOUND_MB
    assert fd1 - fd0 <= FD_BOUND
    assert_files_parse(run)


def test_1000_eval_trials(tmp_path, good):
    demo = Demonstration.load(good / "demo")
    imgs = [cv2.cvtColor(cv2.imread(str(p)), cv2.COLOR_BGR2RGB) for p in sorted((good / "images").glob("*.png"))]
    rng = np.random.default_rng(0)

    def dataset(root, n):
        return write_dataset(root, demo, [imgs[i % len(imgs)] for i in range(n)],
                             [Pose2D(*rng.uniform(-1, 1, 2), 0.0) for _ in range(n)])

    rc, _, err = tkc(["eval", f"dataset={dataset(tmp_path / 'ds_warm', 20)}", f"hydra.run.dir={tmp_path / 'warm'}"])
    assert rc == 0, err
    big = dataset(tmp_path / "ds", 1000)
    rss0, fd0 = rss_mb(), open_fds()
    run = tmp_path / "soak"
    rc, _, err = tkc(["eval", f"dataset={big}", f"hydra.run.dir={run}", "eval.figures=2"])
    assert rc == 0, err
    s = json.loads((run / "summary.json").read_text())
    assert s["status"] == "ok" and s["n"] == 1000
    rss1, fd1 = rss_mb(), open_fds()
    print(f"1000 eval trials: RSS {rss0:.0f} -> {rss1:.0f} MB, open fds {fd0} -> {fd1}")
    assert rss1 - rss0 < RSS_BOUND_MB
    assert fd1 - fd0 <= FD_BOUND
    assert_files_parse(run)
