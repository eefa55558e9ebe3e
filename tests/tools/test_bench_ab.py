"""tools/bench_ab.py: a baseline that is not a tkc checkout is one sentence, exit 2, nothing run."""
from __future__ import annotations

import importlib.util

from tkc_testing import REPO


def test_a_baseline_that_is_not_a_checkout_is_one_sentence(tmp_path, capsys):
    spec = importlib.util.spec_from_file_location("bench_ab", REPO / "tools" / "bench_ab.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    assert mod.main([str(tmp_path), "--repeats", "1"]) == 2
    err = capsys.readouterr().err
    assert "is not a tkc checkout" in err and err.count("\n") == 1
