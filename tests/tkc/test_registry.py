"""The registry against real entry-point metadata (installed tkc + a test-local dist-info)."""
from __future__ import annotations

import json
import shutil

import pytest

from tkc import registry
from tkc.errors import ConfigError
from tkc_testing import install_template


def test_builtins_are_registered_through_entry_points():
    assert {"sift"} <= set(registry.names("descriptor"))
    assert {"argmax"} <= set(registry.names("correspondence"))
    assert {"two_point", "rigid"} <= set(registry.names("solver"))
    assert "sim" in registry.names("sensor") and "sim" in registry.names("robot")
    sift = next(p for p in registry.available("descriptor") if p.name == "sift")
    assert sift.dist == registry.BUILTIN_DIST == "tkc-tactile" and sift.value == "tkc_classic.sift:DenseSift"


def test_unknown_plugin_lists_available():
    with pytest.raises(ConfigError) as e:
        registry.build("descriptor", {"name": "nope"})
    msg = str(e.value)
    assert "unknown descriptor 'nope'" in msg and "sift" in msg


def test_unknown_option_names_the_valid_ones():
    with pytest.raises(ConfigError, match="has no option 'bin_sze'.*bin_size"):
        registry.build("descriptor", {"name": "sift", "bin_sze": 3})


def test_build_sets_name_and_passes_options():
    d = registry.build("descriptor", {"name": "sift", "stride": 8})
    assert d.name == "sift" and d.stride == 8



def test_third_party_plugin_is_listed_and_runs(tmp_path, tkc_cli):
    site = tmp_path / "site"
    install_template(site)
    env = {"PYTHONPATH": str(site)}
    p = tkc_cli(["plugins"], cwd=tmp_path, env=env)
    assert p.returncode == 0, p.stderr
    line = next(l for l in p.stdout.splitlines() if "template_grad" in l)
    assert "tkc-plugin-template" in line and "descriptor=template_grad" in line and "config from tkc-plugin-template" in line
    r = tkc_cli(["run", "descriptor=template_grad", "task=gear", "seed=3", "hydra.run.dir=out"], cwd=tmp_path, env=env)
    assert r.returncode == 0, r.stderr
    s = json.loads((tmp_path / "out" / "summary.json").read_text())
    assert s["choices"]["descriptor"] == "template_grad"
    assert s["iterations"] >= 1
    cfg = (tmp_path / "out" / "config.yaml").read_text()
    assert "cell_px: 8" in cfg  # the option's YAML came from the plugin's own conf package


def test_plugin_without_yaml_gets_a_default_option(tmp_path, tkc_cli):
    site = tmp_path / "site"
    install_template(site)
    shutil.rmtree(site / "tkc_template" / "conf" / "descriptor")
    r = tkc_cli(["run", "descriptor=template_grad", "task=gear", "hydra.run.dir=out"], cwd=tmp_path,
                env={"PYTHONPATH": str(site)})
    assert r.returncode == 0, r.stderr
    assert "name: template_grad" in (tmp_path / "out" / "config.yaml").read_text()
