"""Shared fixtures; helpers live in tkc_testing.py (``from tkc_testing import compose``)."""
from __future__ import annotations

import os
import signal

import pytest

# Under pytest-xdist (pyproject's addopts: ``-n auto``) each worker gets an equal share of the
# cores, so the workers' torch/OpenMP/OpenCV pools (and the ``tkc`` subprocesses they start, which
# inherit the environment) do not oversubscribe the CPU. Read before torch is imported.
if os.environ.get("PYTEST_XDIST_WORKER_COUNT"):
    _share = str(max(1, (os.cpu_count() or 1) // int(os.environ["PYTEST_XDIST_WORKER_COUNT"])))
    for _var in ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS"):
        os.environ.setdefault(_var, _share)

from tkc_testing import run_tkc

# The Ctrl-C tests need SIGINT delivered. A shell that starts pytest in the background (`nohup
# ... &`, some CI runners) leaves SIGINT ignored, and an ignored signal stays ignored in every
# child process (Python then never raises KeyboardInterrupt): restore Python's own handler.
if signal.getsignal(signal.SIGINT) == signal.SIG_IGN:
    signal.signal(signal.SIGINT, signal.default_int_handler)


def pytest_unconfigure(config):
    """An xdist worker is stopped with SIGINT once its tests are done: ignore it then, as before,
    rather than print a KeyboardInterrupt from whatever the worker was tearing down."""
    if os.environ.get("PYTEST_XDIST_WORKER"):
        signal.signal(signal.SIGINT, signal.SIG_IGN)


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
