"""Every option of every config group composes, and builds or fails with one clear TkcError."""
from __future__ import annotations

import pytest
from tkc_testing import compose

from tkc import registry
from tkc.app import sensor_calibration
from tkc.config import builtin_options, register_plugin_configs
from tkc.errors import TkcError

OPTIONS = builtin_options()


def test_every_registered_plugin_has_an_option():
    provided = register_plugin_configs()
    for kind in registry.KINDS:
        for name in registry.names(kind):
            assert name in provided[kind], (kind, name)


@pytest.mark.parametrize("group,option", sorted((g, o) for g in registry.KINDS for o in OPTIONS[g]))
def test_option_composes_and_builds(group, option):
    cfg = compose([f"{group}={option}"])
    node = dict(cfg[group])
    assert node["name"] in registry.names(group), f"{group}/{option}.yaml names an unregistered plugin"
    ctx = registry.BuildContext(task=cfg["task"], calibration=sensor_calibration(cfg["sensor"]))
    if group == "sensor":
        node.pop("calibration", None)
    try:
        obj = registry.build(group, node, ctx)
    except TkcError as e:  # e.g. DINO weights missing offline: must be one clear sentence
        assert len(str(e).splitlines()) == 1 and len(str(e)) > 20
        return
    assert obj.name == node["name"]


@pytest.mark.parametrize("task", sorted(OPTIONS["task"]))
def test_tasks_compose(task):
    cfg = compose([f"task={task}"])
    assert cfg["task"]["name"] == task
