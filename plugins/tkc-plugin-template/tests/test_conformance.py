"""The plugin kit in use: every plugin this distribution registers is checked against its tkc
contract (a descriptor: torch tensors, u/v in pixels, a known image shift recovered; a solver: a
known motion recovered, outliers rejected, a SolverResult; a sensor: the Device lifecycle and its
frames). Run with `pytest` after `pip install -e .`; copy this file into your own plugin and
change DIST and OPTIONS."""
import numpy as np
import pytest

from tkc import testing
from tkc.demo import write_image

DIST = "tkc-plugin-template"  # this distribution's name (pyproject.toml [project] name)
PLUGINS = testing.registered(dist=DIST)


@pytest.fixture
def options(tmp_path):
    """Values for options a plugin requires (here the folder sensor's frames), by plugin."""
    write_image(tmp_path / "000.png", testing.textured_image())
    return {"sensor=template_folder": {"folder": str(tmp_path)}}


def test_the_distribution_registers_plugins():
    assert {str(p) for p in PLUGINS} == {"descriptor=template_grad", "solver=template_trimmed", "sensor=template_folder"}


@pytest.mark.parametrize("plugin", PLUGINS, ids=str)
def test_conformance(plugin, options):
    testing.assert_conforms(plugin, options=options.get(str(plugin)))
