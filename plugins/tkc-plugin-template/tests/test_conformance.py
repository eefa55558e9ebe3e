"""The plugin kit in use: every plugin this distribution registers is checked against its tkc
contract (for the descriptor: torch tensors, u/v in pixels, a known image shift recovered).
Run with `pytest` after `pip install -e .`; copy this file unchanged into your own plugin and
change DIST."""
import pytest

from tkc import testing

DIST = "tkc-plugin-template"  # this distribution's name (pyproject.toml [project] name)
PLUGINS = testing.registered(dist=DIST)


def test_the_distribution_registers_plugins():
    assert PLUGINS, f"no plugin registered by {DIST}: is it installed (pip install -e .)?"


@pytest.mark.parametrize("plugin", PLUGINS, ids=str)
def test_conformance(plugin):
    testing.assert_conforms(plugin)
