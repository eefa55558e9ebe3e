"""The paper's protocol as config, and its boundary failure reproduced in simulation."""
from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest
from hydra import compose, initialize_config_module
from hydra.core.global_hydra import GlobalHydra

from tkc.registry import build
from tkc.types import Pose2D

BLOCK_CORNERS_UV = np.array([[19.0, 66.0], [300.0, 66.0]])  # conf/task/block.yaml


def test_block_left_corner_matches_the_right_one_at_a_large_offset(rig):
    """Sec. V of the paper: with the left corner out of view the matcher picks the right one."""
    s, r = rig(robot={"regrasp_noise": {"x_mm": 0.0, "z_mm": 0.0, "theta_deg": 0.0}})
    # the paper's matcher: grey SIFT, argmax without the mutual check
    desc = build("descriptor", {"name": "sift", "channels": "gray"})
    corr = build("correspondence", {"name": "argmax", "mutual": False})
    r.go_to_demonstration()
    goal = desc.describe_one(s.capture())
    su = s.world.calibration.mm_per_px[0]

    def matches(x_mm):
        r.release()
        s.world.offset = Pose2D(x_mm, 0.0, 0.0)
        r.grasp(0.0)
        return corr.match(goal, desc.describe_one(s.capture()), BLOCK_CORNERS_UV).current_uv

    small = matches(0.5)
    true_small = BLOCK_CORNERS_UV[:, 0] - 0.5 / su
    assert np.abs(small[:, 0] - true_small).max() < 4  # both corners in view: found
    confused = 0
    for x_mm in (3.0, 4.0, 6.0):  # the left corner has left the field ...
        assert BLOCK_CORNERS_UV[0, 0] - x_mm / su < 0
        right_now = BLOCK_CORNERS_UV[1, 0] - x_mm / su  # where the right corner is now
        confused += abs(matches(x_mm)[0, 0] - right_now) < 15  # ... and its keypoint landed on the right corner
    assert confused >= 2


def test_paper_protocol_preset_composes():
    GlobalHydra.instance().clear()
    from tkc.config import register_plugin_configs

    register_plugin_configs()
    with initialize_config_module(config_module="tkc.conf", version_base="1.3"):
        cfg = compose(config_name="config", overrides=["+experiment=paper_protocol", "task=key"], return_hydra_config=True)
    GlobalHydra.instance().clear()
    assert dict(cfg.robot.initial_offset) == {"x_mm": 5.0, "z_mm": 5.0, "theta_deg": 0.0}
    assert cfg.robot.name == "sim" and cfg.task.object.kind == "key"
    assert cfg.hydra.sweeper.params.seed == "range(0,20)"


@pytest.mark.slow  # closed loop
@pytest.mark.parametrize("task", ["block", pytest.param("key", marks=pytest.mark.slow)])
def test_paper_protocol_runs(tmp_path, task):
    res = subprocess.run([sys.executable, "-m", "tkc.cli", "run", "+experiment=paper_protocol", f"task={task}", "seed=1",
                          f"hydra.run.dir={tmp_path}"], capture_output=True, text=True, timeout=300,
                         cwd=tmp_path)  # not the repo root: `-m` would import tkc from the source tree
    assert res.returncode == 0, res.stderr[-2000:]
    s = json.loads((tmp_path / "summary.json").read_text())
    start = s["initial_true_offset"]  # the protocol's start: uniform in +-5 mm, no rotation
    assert abs(start["x_mm"]) <= 5.0 and abs(start["z_mm"]) <= 5.0 and abs(start["theta_deg"]) < 1.0, start
    assert s["choices"]["task"] == task and s["status"] in ("converged", "max_iters", "refused", "ambiguous")
    records = [json.loads(line) for line in (tmp_path / "iterations.jsonl").read_text().splitlines()]
    assert len(records) == s["iterations"] >= 1 and all("true_offset" in r for r in records)
    result = [line for line in res.stdout.splitlines() if line.startswith("result: ")]
    assert len(result) == 1 and result[0].startswith(f"result: {s['status']}"), res.stdout[-2000:]
    assert f"success={s['success']}" in result[0] and f"iterations={s['iterations']}" in result[0]
