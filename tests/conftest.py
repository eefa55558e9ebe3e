"""Shared fixtures; helpers live in tkc_testing.py (``from tkc_testing import compose``)."""
from __future__ import annotations

import pytest

from tkc_testing import run_tkc


@pytest.fixture
def tkc_cli():
    return run_tkc
