"""The plugin template as its author uses it: installed (a real dist-info), its own pytest runs
tkc.testing's conformance suite on its plugins and passes; it depends on tkc's distribution
name, never PyPI's unrelated `tkc`."""
from __future__ import annotations

import shutil
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest
from tkc_testing import REPO, TEMPLATE, install_template


def test_template_depends_on_the_tkc_distribution_name():
    ours = tomllib.loads((REPO / "pyproject.toml").read_text())["project"]["name"]
    deps = tomllib.loads((TEMPLATE / "pyproject.toml").read_text())["project"]["dependencies"]
    assert ours == "tkc-tactile" and deps == [ours]


@pytest.mark.slow  # subprocess: pytest of the template
def test_template_conformance_suite_passes(tmp_path):
    site = tmp_path / "site"
    install_template(site)
    shutil.copytree(TEMPLATE / "tests", tmp_path / "tpl" / "tests")
    env = {"PYTHONPATH": str(site), "PATH": str(Path(sys.executable).parent)}
    p = subprocess.run([sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", "tests"], cwd=tmp_path / "tpl",
                       env=env, capture_output=True, text=True, timeout=300)
    assert p.returncode == 0, p.stdout + p.stderr
    assert "4 passed" in p.stdout, p.stdout  # the registration test and its descriptor, solver and sensor


@pytest.mark.slow  # subprocess: pytest of the template
def test_a_broken_template_fails_its_own_suite(tmp_path):
    site = tmp_path / "site"
    install_template(site)
    src = site / "tkc_template" / "descriptor.py"
    src.write_text(src.read_text().replace("* self.stride + off", "+ 0.0"))  # u/v as grid indices
    shutil.copytree(TEMPLATE / "tests", tmp_path / "tpl" / "tests")
    env = {"PYTHONPATH": str(site), "PATH": str(Path(sys.executable).parent)}
    p = subprocess.run([sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", "tests"], cwd=tmp_path / "tpl",
                       env=env, capture_output=True, text=True, timeout=300)
    assert p.returncode == 1 and "not its grid index" in p.stdout, p.stdout
