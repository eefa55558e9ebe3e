"""Broken and clashing third-party plugin distributions, installed as real metadata (a test-local
``*.dist-info`` with ``entry_points.txt`` and ``METADATA`` on the path, npe2 style; no mocks):
each is reported in one line naming its distribution and file, and none of them affects the
other plugins, ``tkc plugins`` or ``tkc run task=gear``."""
from __future__ import annotations

import json
import sys
from pathlib import Path

import pytest

from tkc_testing import fake_dist

from tkc import registry
from tkc.errors import ConfigError
from tkc.testing import assert_says


EVIL = '''
class Evil:
    """A solver that must never be used in place of the built-in ransac."""
    def __init__(self, evil_opt=0):
        raise RuntimeError("the shadowing ransac was used")
'''


def make_site(site: Path) -> None:
    # 1. a plugin whose package raises on import (OpenCV's missing libGL) and ships a conf package
    fake_dist(site, "broken-cv", {"tkc.descriptor": {"broken_desc": "broken_cv.desc:D"},
                                  "tkc.conf": {"broken_cv": "broken_cv.conf"},
                                  "tkc.command": {"boom": "broken_cv.cmd:main"}},
              {"broken_cv/__init__.py": "raise ImportError('libGL.so.1: cannot open shared object file')\n",
               "broken_cv/desc.py": "class D: pass\n", "broken_cv/conf/__init__.py": "",
               "broken_cv/conf/descriptor/broken_desc.yaml": "name: broken_desc\n"})
    # 2. a conf package with a malformed YAML next to a good one
    fake_dist(site, "bad-yaml", {"tkc.conf": {"bad_yaml": "bad_yaml.conf"}},
              {"bad_yaml/__init__.py": "", "bad_yaml/conf/__init__.py": "",
               "bad_yaml/conf/solver/weird.yaml": "name: [rigid\nweighted: {\n",
               "bad_yaml/conf/experiment/one_iter.yaml": "# @package _global_\nloop:\n  max_iters: 1\n"})
    # 3. an entry point named like a built-in (ransac), its own ransac YAML, and an alias YAML
    #    whose name: is another plugin's
    fake_dist(site, "shadow-solvers", {"tkc.solver": {"ransac": "shadow_solvers.s:Evil"},
                                       "tkc.conf": {"shadow_solvers": "shadow_solvers.conf"}},
              {"shadow_solvers/__init__.py": "", "shadow_solvers/s.py": EVIL,
               "shadow_solvers/conf/__init__.py": "",
               "shadow_solvers/conf/solver/ransac.yaml": "name: ransac\nevil_opt: 1\n",
               "shadow_solvers/conf/solver/robust.yaml": "name: rigid\nweighted: true\n"})
    # 4. a conf package with a missing dependency
    fake_dist(site, "needs-dep", {"tkc.conf": {"needs_dep": "needs_dep.conf"}},
              {"needs_dep/__init__.py": "", "needs_dep/conf/__init__.py": "import tkc_no_such_dependency\n",
               "needs_dep/conf/solver/dep_solver.yaml": "name: rigid\n"})


def warnings(stderr: str) -> list[str]:
    return [l for l in stderr.splitlines() if l.startswith("tkc: warning: ")]


def assert_reported(stderr: str) -> None:
    assert "Traceback" not in stderr, stderr
    w = warnings(stderr)
    one = lambda *words: [l for l in w if all(x in l for x in words)]  # noqa: E731
    assert len(one("broken-cv", "broken_cv/__init__.py", "ImportError", "libGL")) == 1, w
    assert len(one("bad-yaml", "weird.yaml", "not valid YAML")) == 1, w
    assert len(one("'ransac'", "shadow-solvers", "tkc-tactile", "using tkc-tactile's", "built-in wins")) == 1, w
    assert len(one("shadow-solvers", "robust.yaml", "'name: rigid' differs from the file name")) == 1, w
    assert len(one("needs-dep", "ModuleNotFoundError", "tkc_no_such_dependency")) == 1, w
    assert len(w) == 5, w  # nothing else: one line per problem, none about tkc's own plugins


def test_plugins_listing_survives_broken_and_clashing_distributions(tmp_path, tkc_cli):
    site = tmp_path / "site"
    make_site(site)
    p = tkc_cli(["plugins"], cwd=tmp_path, env={"PYTHONPATH": str(site)})
    assert p.returncode == 0, p.stderr
    assert_reported(p.stderr)
    ransac = next(l for l in p.stdout.splitlines() if "solver=ransac" in l)
    assert "from tkc-tactile" in ransac and "tkc_classic.solvers:RansacSolver" in ransac
    assert "descriptor=broken_desc" in p.stdout and "descriptor=sift" in p.stdout  # listed without importing
    b = tkc_cli(["boom"], cwd=tmp_path, env={"PYTHONPATH": str(site)})  # a broken command: one sentence
    err = [l for l in b.stderr.splitlines() if l.startswith("tkc: error: ")]
    assert b.returncode == 2 and len(err) == 1 and "Traceback" not in b.stderr, b.stderr
    assert "command 'boom'" in err[0] and "from broken-cv 0.1.0" in err[0] and "broken_cv/__init__.py:1" in err[0]


@pytest.mark.slow
def test_plugins_check_reports_per_plugin_with_broken_distributions(tmp_path, tkc_cli):
    site = tmp_path / "site"
    make_site(site)
    c = tkc_cli(["plugins", "--check"], cwd=tmp_path, env={"PYTHONPATH": str(site)})
    assert c.returncode == 1  # the broken plugin fails the check ...
    line = {l.split()[0]: l for l in c.stdout.splitlines() if l.startswith("  ")}
    assert "BROKEN" in line["broken_desc"] and "broken-cv" in line["broken_desc"] and "libGL" in line["broken_desc"]
    for ok in ("contact", "sift", "argmax", "ransac", "rigid"):  # ... and nothing else
        assert line[ok].rstrip().endswith("ok"), line[ok]
    assert_reported(c.stderr)


@pytest.mark.slow
def test_run_survives_broken_and_clashing_distributions(tmp_path, tkc_cli):
    site = tmp_path / "site"
    make_site(site)
    r = tkc_cli(["run", "task=gear", "seed=0", "+experiment=one_iter", "hydra.run.dir=out"], cwd=tmp_path,
                env={"PYTHONPATH": str(site)})
    assert r.returncode == 0, r.stderr
    assert_reported(r.stderr)
    s = json.loads((tmp_path / "out" / "summary.json").read_text())
    assert s["choices"]["solver"] == "ransac" and s["iterations"] == 1  # the good YAML of bad-yaml applied
    assert "evil_opt" not in (tmp_path / "out" / "config.yaml").read_text()  # the built-in ransac ran


def test_the_winner_of_a_clash_is_explicit(tmp_path, monkeypatch):
    site = tmp_path / "site"
    make_site(site)
    monkeypatch.syspath_prepend(str(site))
    monkeypatch.delenv(registry.PREFER_ENV, raising=False)
    assert registry.load("solver", "ransac").__module__ == "tkc_classic.solvers"
    assert registry.clashes("tkc.solver") == {"ransac": ("tkc-tactile", ["shadow-solvers"])}
    monkeypatch.setenv(registry.PREFER_ENV, "shadow-solvers")
    assert registry.load("solver", "ransac").__name__ == "Evil"
    assert "listed in $TKC_PLUGIN_PREFER" in next(l for l in registry.problems() if "'ransac'" in l)
    with pytest.raises(ConfigError) as e:
        registry.load("descriptor", "broken_desc")
    assert_says(e, key="descriptor plugin", value="'broken_desc'", says=["from broken-cv 0.1.0", "failed to import",
                                                                         "broken_cv/__init__.py:1", "ImportError: libGL"])


def test_two_third_party_distributions_clash_by_name_not_by_path_order(tmp_path, monkeypatch):
    for i, dist in enumerate(["zeta-plugins", "alpha-plugins"]):  # zeta first on the path
        site = tmp_path / f"site{i}"
        mod = dist.replace("-", "_")
        fake_dist(site, dist, {"tkc.solver": {"clashy": f"{mod}.s:S"}}, {f"{mod}/__init__.py": "",
                                                                         f"{mod}/s.py": "class S: pass\n"})
        monkeypatch.syspath_prepend(str(site))
    monkeypatch.delenv(registry.PREFER_ENV, raising=False)
    assert registry.load("solver", "clashy").__module__ == "alpha_plugins.s"
    assert registry.clashes("tkc.solver")["clashy"] == ("alpha-plugins", ["zeta-plugins"])


def test_a_plugin_may_have_its_own_name_option():
    """``name`` selects the plugin; the plugin's own ``name`` option is passed as ``name_``."""
    from tkc_gelsight.sensor import GelSightMini

    s = registry.build("sensor", {"name": "gelsight_mini", "name_": "GelSight Mini R0B 2B2T-VWXR"})
    assert isinstance(s, GelSightMini) and s.camera_name == "GelSight Mini R0B 2B2T-VWXR" and s.name == "gelsight_mini"
    with pytest.raises(ConfigError, match="has no option 'name_'"):
        registry.build("solver", {"name": "rigid", "name_": "x"})


def test_matches_cache_key_follows_the_plugins_version_and_code(tmp_path, monkeypatch):
    """Reinstalling a changed plugin (new version, or edited code in an editable install) is a
    cache miss, not a stale [cache hit]."""
    from tkc.eval.cache import matches_key

    def key(site_name: str, version: str, body: str) -> str:
        site = tmp_path / site_name
        fake_dist(site, "my-desc", {"tkc.descriptor": {"mine": "my_desc.d:D"}},
                  {"my_desc/__init__.py": "", "my_desc/d.py": body}, version=version)
        with monkeypatch.context() as m:
            m.syspath_prepend(str(site))
            for mod in ("my_desc", "my_desc.d"):  # each install is seen by a fresh process
                m.delitem(sys.modules, mod, raising=False)
            return matches_key("data", {"name": "mine", "stride": 4}, {"name": "argmax", "mutual": True}, [[1, 2]])

    base = key("a", "0.1.0", "class D:\n    pass\n")
    assert key("b", "0.1.0", "class D:\n    pass\n") == base  # same dist, version and code: same key
    assert key("c", "0.2.0", "class D:\n    pass\n") != base  # a new version
    assert key("d", "0.1.0", "class D:\n    x = 1\n") != base  # edited code, same version


SHORT = '''
class D:
    """A third-party descriptor with plain type hints and its own ``name`` option."""
    def __init__(self, cell_px: int = 8, gain: float = 1.0, rows: tuple = (1, 2), name: str = "mine"):
        pass


class S:
    def __init__(self, k: int = 3, source: str = "???"):
        pass
'''


def test_a_third_party_yaml_may_list_its_generated_defaults_node(tmp_path, tkc_cli):
    """Defaults come from the constructor: a plugin's YAML may be just ``name:`` and the generated
    ``/tkc_defaults/<kind>/<name>@_here_`` node (plus what it overrides); a plugin without a YAML
    composes with every option at its default; a broken plugin whose YAML lists its node still
    composes, and selecting it gives the plugin's own sentence."""
    site = tmp_path / "site"
    head = "defaults:\n  - /tkc_defaults/descriptor/{n}@_here_\n  - _self_\nname: {n}\n"
    fake_dist(site, "short-yaml", {"tkc.descriptor": {"short": "short_yaml.d:D", "broken_short": "short_yaml.broken:B"},
                                   "tkc.solver": {"bare": "short_yaml.d:S"},
                                   "tkc.conf": {"short_yaml": "short_yaml.conf"}},
              {"short_yaml/__init__.py": "", "short_yaml/d.py": SHORT,
               "short_yaml/broken.py": "raise ImportError('libGL.so.1: cannot open shared object file')\n",
               "short_yaml/conf/__init__.py": "",
               "short_yaml/conf/descriptor/short.yaml": head.format(n="short") + "gain: 2.0\n",
               "short_yaml/conf/descriptor/broken_short.yaml": head.format(n="broken_short")})
    env = {"PYTHONPATH": str(site)}
    r = tkc_cli(["run", "descriptor=short", "solver=bare", "--cfg", "job"], cwd=tmp_path, env=env)
    assert r.returncode == 0 and "Traceback" not in r.stderr, r.stderr
    import yaml

    cfg = yaml.safe_load(r.stdout)
    assert cfg["descriptor"] == {"name": "short", "cell_px": 8, "gain": 2.0, "rows": [1, 2], "name_": "mine"}
    assert cfg["solver"] == {"name": "bare", "k": 3, "source": "???"}
    b = tkc_cli(["run", "descriptor=broken_short", f"hydra.run.dir={tmp_path / 'out'}"], cwd=tmp_path, env=env)
    err = [l for l in b.stderr.splitlines() if l.startswith("tkc: error: ")]
    assert b.returncode == 2 and len(err) == 1 and "Traceback" not in b.stderr, b.stderr
    assert "descriptor plugin 'broken_short'" in err[0] and "failed to import" in err[0] and "libGL" in err[0], err
    s = tkc_cli(["run", "solver=bare", f"hydra.run.dir={tmp_path / 'out2'}"], cwd=tmp_path, env=env)
    assert "tkc: error: solver.source is required by solver 'bare'; set solver.source=..." in s.stderr, s.stderr
