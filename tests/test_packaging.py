"""`pip install .` (a wheel, not editable) gives a working tkc: conf/ and plugins/ ship."""
from __future__ import annotations

import json
import os
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]


def test_every_package_directory_is_listed():
    tool = tomllib.loads((REPO / "pyproject.toml").read_text())["tool"]["setuptools"]
    listed, dirs = set(tool["packages"]), tool["package-dir"]
    for pkg, d in dirs.items():
        for init in (REPO / d).rglob("__init__.py"):
            rel = init.parent.relative_to(REPO / d)
            if "__pycache__" in rel.parts:
                continue
            name = ".".join([pkg, *rel.parts])
            assert name in listed, f"package {name} ({init.parent}) is missing from pyproject's packages list"


def test_no_folder_on_the_tests_pythonpath_shadows_a_first_party_package():
    """pytest puts ``pythonpath`` on sys.path; a folder there named like a package (tests/'s own
    ``tkc/``) becomes that package's namespace under an editable install, and ``tkc.shape`` or
    ``tkc.eval`` then import from the tests (every simulator test failed so)."""
    cfg = tomllib.loads((REPO / "pyproject.toml").read_text())
    tool = cfg["tool"]
    packages = {p.split(".")[0] for p in tool["setuptools"]["packages"]}
    for entry in tool["pytest"]["ini_options"]["pythonpath"]:
        clash = sorted(d.name for d in (REPO / entry).iterdir() if d.is_dir() and d.name in packages)
        assert not clash, f"pythonpath entry {entry!r} holds folders named like packages: {clash}"


@pytest.mark.slow  # subprocess: builds and installs the wheel
def test_wheel_install_runs(tmp_path):
    wheel_dir, target = tmp_path / "wheel", tmp_path / "site"
    subprocess.run([sys.executable, "-m", "pip", "wheel", "--no-deps", "--no-build-isolation", "-q", "-w",
                    str(wheel_dir), str(REPO)], check=True, capture_output=True)
    whl = next(wheel_dir.glob("tkc_tactile-*.whl"))  # the distribution is tkc-tactile (PyPI's tkc is unrelated)
    subprocess.run([sys.executable, "-m", "pip", "install", "--no-deps", "-q", "--target", str(target), str(whl)],
                   check=True, capture_output=True)
    env = {**os.environ, "PYTHONPATH": str(target)}
    code = ("import sys, tkc, tkc_classic; from tkc.cli import main; "
            "assert tkc.__file__.startswith(sys.argv[1]), tkc.__file__; sys.exit(main(sys.argv[2:]))")
    run = tmp_path / "run"
    run.mkdir()
    p = subprocess.run([sys.executable, "-c", code, str(target), "run", "task=block", "seed=0", "hydra.run.dir=out"],
                       cwd=run, env=env, capture_output=True, text=True)
    assert p.returncode == 0, p.stderr
    assert json.loads((run / "out" / "summary.json").read_text())["choices"]["task"] == "block"
    assert (target / "tkc" / "conf" / "config.yaml").is_file()
    # report.html from the installed package's templates (package data), not the checkout's
    p = subprocess.run([sys.executable, "-c", code, str(target), "report", "out", "--html"], cwd=run, env=env,
                       capture_output=True, text=True)
    assert p.returncode == 0, p.stderr
    assert (target / "tkc" / "templates" / "report" / "run.html.j2").is_file()
    assert 'class="card" id="iter-0"' in (run / "out" / "report.html").read_text()
