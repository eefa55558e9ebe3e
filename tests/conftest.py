"""Shared fixtures; helpers live in tkc_testing.py (``from tkc_testing import compose``)."""
from __future__ import annotations

import signal

import pytest

from tkc_testing import run_tkc

# The Ctrl-C tests need SIGINT delivered. A shell that starts pytest in the background (`nohup
# ... &`, some CI runners) leaves SIGINT ignored, and an ignored signal stays ignored in every
# child process (Python then never raises KeyboardInterrupt): restore Python's own handler.
if signal.getsignal(signal.SIGINT) == signal.SIG_IGN:
    signal.signal(signal.SIGINT, signal.default_int_handler)


@pytest.fixture
def tkc_cli():
    return run_tkc


def pytest_collection_modifyitems(config, items):
    """Tiers: a test using ``tkc_cli`` runs ``tkc`` in a subprocess, so it is ``slow`` (CI runs
    everything; ``pytest -m "not slow"`` is the quick tier). Other slow tests (closed loops,
    other subprocesses) say ``@pytest.mark.slow`` themselves."""
    for item in items:
        if "tkc_cli" in getattr(item, "fixturenames", ()):
            item.add_marker(pytest.mark.slow)
