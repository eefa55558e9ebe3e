"""tkc.provenance: the override or file a config value came from."""
from __future__ import annotations

from tkc.provenance import find


def _conf(tmp_path):
    (tmp_path / "experiment").mkdir()
    (tmp_path / "experiment" / "mine.yaml").write_text("# @package _global_\nloop:\n  tau_mm: -3\n")
    (tmp_path / "experiment" / "local.yaml").write_text("loop:\n  tau_mm: -3\n")  # package experiment: not loop
    (tmp_path / "descriptor").mkdir()
    (tmp_path / "descriptor" / "fine.yaml").write_text("name: sift\nstride: 2\n")
    (tmp_path / "config.yaml").write_text("seed: 0\ntask:\n  keypoints_uv: [[1, 2]]\n")
    return [("file", str(tmp_path))]


def test_an_override_wins_over_every_file(tmp_path):
    src = _conf(tmp_path)
    ch = {"experiment": "mine", "descriptor": "fine"}
    assert find("loop.tau_mm", ["+experiment=mine", "loop.tau_mm=-1"], ch, "config", src) == "the override loop.tau_mm=-1"
    assert find("robot.slip.probability", ["robot.slip={probability: 2}"], ch, "config", src) == \
        "the override robot.slip={probability: 2}"
    assert find("descriptor.stride", ["descriptor=fine"], ch, "config", src) == str(tmp_path / "descriptor" / "fine.yaml")


def test_a_file_is_named_where_it_states_the_key(tmp_path):
    src = _conf(tmp_path)
    assert find("loop.tau_mm", [], {"experiment": "mine"}, "config", src) == str(tmp_path / "experiment" / "mine.yaml")
    assert find("loop.tau_mm", [], {"experiment": "local"}, "config", src) is None
    assert find("task.keypoints_uv[0][1]", [], {}, "config", src) == str(tmp_path / "config.yaml")
    assert find("loop.tau_deg", [], {"experiment": "mine"}, "config", src) is None  # a Python default
