"""The registry against real entry-point metadata (installed tkc + a test-local dist-info)."""
from __future__ import annotations

import json
import shutil

import pytest

from tkc import registry
from tkc.errors import ConfigError
from tkc_testing import install_template
from tkc.testing import assert_says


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
    assert_says(e, key="descriptor", value="nope", says=["unknown descriptor", "sift"])


def test_unknown_option_names_the_valid_ones():
    with pytest.raises(ConfigError) as e:
        registry.build("descriptor", {"name": "sift", "bin_sze": 3})
    assert_says(e, key="descriptor 'sift'", says=["has no option 'bin_sze'", "its options are: bin_size, stride"])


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


# ---- plugin authoring: unknown groups, clashes warned on use, provenance ---------------------------

SHADOW = '''
from tkc.geometry import fit_two_point
from tkc.interfaces import DisplacementSolver
from tkc.types import SolverResult

class Shadow(DisplacementSolver):
    min_points = max_points = 2
    def solve(self, g, c, s):
        return SolverResult(*fit_two_point(g, c))
'''


@pytest.fixture
def site(tmp_path, monkeypatch):
    from tkc_testing import fake_dist

    site = tmp_path / "site"
    fake_dist(site, "fancy-solvers", {"tkc.solver": {"two_point": "fancy_solvers.s:Shadow"},
                                      "tkc.descriptors": {"fancy_desc": "fancy_solvers.s:Shadow"}},
              {"fancy_solvers/__init__.py": "", "fancy_solvers/s.py": SHADOW}, version="2.1.0")
    monkeypatch.syspath_prepend(str(site))
    monkeypatch.delenv(registry.PREFER_ENV, raising=False)
    monkeypatch.setattr(registry, "_warned", set())
    return site


def test_a_misspelt_group_warns_once_naming_the_known_ones(site, capsys):
    from tkc.cli import warn_problems

    (line,) = registry.unknown_groups()
    assert "fancy-solvers registers 'fancy_desc' in the unknown entry-point group 'tkc.descriptors'" in line
    assert "did you mean 'tkc.descriptor'?" in line and "tkc.solver" in line and "tkc.observer" in line
    warn_problems()
    warn_problems()
    assert capsys.readouterr().err.count("tkc.descriptors") == 1


def test_a_clash_is_warned_only_when_its_name_is_used(site, capsys):
    registry.build("solver", {"name": "rigid"})
    assert capsys.readouterr().err == ""  # the two_point clash is not this command's business
    registry.build("solver", {"name": "two_point"})
    registry.build("solver", {"name": "two_point"})
    err = capsys.readouterr().err.splitlines()
    assert len(err) == 1 and "'two_point' is registered by tkc-tactile and fancy-solvers; using tkc-tactile's" in err[0]


def test_observers_are_discovered_by_the_registry_with_its_clash_policy(site, tmp_path, monkeypatch):
    from tkc_testing import fake_dist

    from tkc import events

    fake_dist(tmp_path / "site", "aaa-viewers", {"tkc.observer": {"rerun": "aaa_viewers:V"}}, {"aaa_viewers.py": ""})
    assert events.available()["rerun"].value == "tkc_rerun.observer:RerunObserver"  # the built-in, not path order
    monkeypatch.setenv(registry.PREFER_ENV, "aaa-viewers")
    assert events.available()["rerun"].value == "aaa_viewers:V"


def test_provenance_names_the_class_actually_used(site, monkeypatch, tmp_path):
    from tkc.cli import plugins_label
    from tkc.eval.table import job_rows

    own = registry.provenance("solver", "two_point")
    assert own["value"] == "tkc_classic.solvers:TwoPointSolver" and own["dist"] == registry.BUILTIN_DIST
    version = own["version"]
    assert plugins_label({"solver": "two_point"}, {"solver": own}) == f"solver=two_point [tkc-tactile {version}]"
    monkeypatch.setenv(registry.PREFER_ENV, "fancy-solvers")
    prov = registry.provenance("solver", "two_point")
    assert prov == {"name": "two_point", "value": "fancy_solvers.s:Shadow", "dist": "fancy-solvers", "version": "2.1.0"}
    assert isinstance(registry.build("solver", {"name": "two_point"}), __import__("fancy_solvers.s").s.Shadow)
    plugins = {"descriptor": registry.provenance("descriptor", "sift"), "solver": prov}
    label = plugins_label({"descriptor": "sift", "solver": "two_point"}, plugins)
    assert label == f"descriptor=sift solver=two_point (fancy_solvers.s:Shadow from fancy-solvers 2.1.0) [tkc-tactile {version}]"
    job = tmp_path / "sweep" / "0"
    job.mkdir(parents=True)
    (job / "summary.json").write_text(json.dumps({"status": "converged", "choices": {"task": "gear", "solver": "two_point",
                                                                                     "descriptor": "sift"},
                                                  "plugins": plugins}))
    (row,) = job_rows([tmp_path / "sweep"])
    assert row["solver"] == "two_point (fancy_solvers.s:Shadow from fancy-solvers 2.1.0)" and row["descriptor"] == "sift"
    assert "solver=fancy_solvers.s:Shadow@fancy-solvers==2.1.0" in row["plugins"]


@pytest.mark.slow
def test_the_run_header_and_summary_name_every_selected_plugin(tmp_path, tkc_cli, site):
    r = tkc_cli(["run", "task=gear", "seed=0", "solver=two_point", "loop.max_iters=1", "hydra.run.dir=out"],
                cwd=tmp_path, env={"PYTHONPATH": str(site), registry.PREFER_ENV: "fancy-solvers"})
    assert r.returncode == 0, r.stderr
    header = r.stdout.splitlines()[0]
    assert "solver=two_point (fancy_solvers.s:Shadow from fancy-solvers 2.1.0)" in header
    assert "descriptor=contact correspondence=argmax" in header and "[tkc-tactile " in header
    s = json.loads((tmp_path / "out" / "summary.json").read_text())
    assert s["plugins"]["solver"]["value"] == "fancy_solvers.s:Shadow" and s["plugins"]["sensor"]["dist"] == "tkc-tactile"
    assert sum("'two_point' is registered by" in l for l in r.stderr.splitlines()) == 1
