"""The shipped presets (tkc.conf/experiment): they compose, pass the schema and run."""
from __future__ import annotations

import json

import pytest
from tkc import settings
from tkc.cli import main
from tkc_testing import compose


def test_the_paper_preset_switches_every_improvement_off():
    c = compose(["+experiment=paper", "task=gear"])
    assert c["solver"] == {"name": "two_point"}
    assert c["descriptor"]["name"] == "sift" and c["descriptor"]["channels"] == "gray"
    assert c["correspondence"]["mutual"] is False
    assert c["confidence"]["partial_steps"] is False and c["confidence"]["max_residual_mm"] == 1000
    assert c["pipeline"]["subtract_background"] is False and c["pipeline"]["contact"] is False
    assert c["pipeline"]["extra_keypoints"] == 0 and c["loop"]["fresh_background"] is False
    settings.validate(c)  # every key it sets is a known, valid option


def test_the_paper_preset_composes_with_the_protocol_preset():
    c = compose(["+experiment=[paper,paper_protocol]", "task=block"])
    assert c["solver"]["name"] == "two_point" and c["robot"]["initial_offset"]["theta_deg"] == 0.0


@pytest.mark.slow
def test_the_paper_preset_runs(tmp_path, capsys):
    code = main(["run", "+experiment=paper", "task=gear", "loop.max_iters=2", f"hydra.run.dir={tmp_path / 'out'}"])
    out = capsys.readouterr().out
    assert code == 0, out
    assert "solver=two_point" in out.splitlines()[0]
    s = json.loads((tmp_path / "out" / "summary.json").read_text())
    assert s["iterations"] >= 1 and s["choices"]["solver"] == "two_point"


def _options(group: str) -> list[str]:
    from importlib import resources

    return sorted(f.name[:-5] for f in (resources.files("tkc.conf") / group).iterdir() if f.name.endswith(".yaml"))


@pytest.mark.parametrize("task", _options("task"))
def test_every_task_passes_the_schema(task):
    s = settings.validate(compose([f"task={task}"]))
    assert s.task.name == task and s.task.keypoints_uv and len(s.task.keypoints_uv[0]) == 2


def _leaves(node, prefix=""):
    """``(dotted key, value)`` of every value a YAML node states (mappings walked, lists kept whole)."""
    for k, v in node.items():
        if isinstance(v, dict) and v:
            yield from _leaves(v, f"{prefix}{k}.")
        else:
            yield f"{prefix}{k}", v


@pytest.mark.parametrize("experiment", _options("experiment"))
def test_every_experiment_preset_passes_the_schema_and_sets_what_it_states(experiment):
    import yaml
    from importlib import resources

    from omegaconf import OmegaConf

    c = compose([f"+experiment={experiment}", "task=gear"])
    settings.validate(c)
    stated = yaml.safe_load((resources.files("tkc.conf") / "experiment" / f"{experiment}.yaml").read_text())
    leaves = list(_leaves({k: v for k, v in stated.items() if k not in ("defaults", "hydra")}))
    assert leaves, f"{experiment}.yaml states no value"
    cfg = OmegaConf.create(c)
    for key, value in leaves:  # each value the preset states is in the composed config
        assert OmegaConf.select(cfg, key) == value, (experiment, key)
