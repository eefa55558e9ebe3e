"""Hydra through its public API (tkc/jobguard.py): a group's options from the config loader,
Hydra's errors raised to tkc by HYDRA_FULL_ERROR (no patched internals), and hydra.main's flags."""
from __future__ import annotations

import os
from importlib import resources

import pytest
from hydra.errors import MissingConfigException

from tkc import jobguard
from tkc.config import register_plugin_configs
from tkc.errors import ConfigError
from tkc.testing import assert_says


def _yaml_names(group: str) -> list[str]:
    return sorted(f.name[:-5] for f in (resources.files("tkc.conf") / group).iterdir() if f.name.endswith(".yaml"))


def test_a_groups_options_come_from_the_config_loader():
    register_plugin_configs()
    assert jobguard.group_options("task") == _yaml_names("task")
    assert {"sift", "contact"} <= set(jobguard.group_options("descriptor"))
    assert jobguard.group_options("no_such_group") == []


def test_a_group_set_to_a_non_name_lists_its_options():
    register_plugin_configs()
    msg = jobguard.bad_group_override(["seed=1", "task=3"])
    assert msg.startswith("task=3 is not an option name of 'task'; the options are ")
    assert msg.endswith(", ".join(_yaml_names("task")))
    assert jobguard.bad_group_override(["task=gear", "loop.tau_mm=3"]) is None


@pytest.mark.parametrize("before", [None, "0"])
def test_hydra_errors_raise_through_and_the_environment_is_restored(monkeypatch, before):
    if before is None:
        monkeypatch.delenv(jobguard.FULL_ERROR, raising=False)
    else:
        monkeypatch.setenv(jobguard.FULL_ERROR, before)
    with pytest.raises(ConfigError) as e:
        with jobguard.hydra_errors([]):
            assert os.environ[jobguard.FULL_ERROR] == "1"  # Hydra raises instead of printing and exiting 1
            raise MissingConfigException("Could not find 'nosuch'", missing_cfg_file="nosuch")
    assert_says(e, key="config", value="'nosuch'", says=["was not found", "check the name"])
    assert os.environ.get(jobguard.FULL_ERROR) == before


def test_flags_among_the_overrides_are_moved_in_front():
    assert jobguard.hydra_argv(["dataset=D", "-m", "solver=a,b"], "tkc eval") == ["-m", "dataset=D", "solver=a,b"]
    assert jobguard.hydra_argv(["--cfg", "job", "task=gear"]) == ["--cfg", "job", "task=gear"]


def test_a_bad_flag_is_one_sentence():
    with pytest.raises(ConfigError) as e:
        jobguard.hydra_argv(["--cfg", "nope"], "tkc run")
    msg = str(e.value)
    assert msg.startswith("tkc run: argument --cfg/-c: invalid choice: 'nope'") and msg.endswith("see 'tkc run --help'")
    assert "\n" not in msg


def test_the_flags_are_hydra_mains_own():
    """tkc's copy of hydra.main's flags (its parser is internal) against the installed Hydra's."""
    from hydra._internal.utils import get_args_parser  # only here: to notice a Hydra that changed them

    theirs = {a.dest: sorted(a.option_strings) for a in get_args_parser()._actions}
    ours = {a.dest: sorted(a.option_strings) for a in jobguard.hydra_args_parser("tkc run")._actions}
    assert ours == theirs
