"""tools/compare_runs.py on two folders of runs: the same dP agrees, a moved one, another kind or a
missing run does not, an empty folder is one sentence."""
from __future__ import annotations

import importlib.util
import json

from tkc_testing import REPO


def _tool():
    spec = importlib.util.spec_from_file_location("compare_runs", REPO / "tools" / "compare_runs.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def _run(root, rel: str, dps: list[tuple[float, float, float]], kind: str = "full") -> None:
    d = root / rel
    d.mkdir(parents=True)
    lines = [json.dumps({"iteration": i, "kind": kind, "action": "shift",
                         "displacement": {"x_mm": x, "z_mm": z, "theta_deg": t}}) for i, (x, z, t) in enumerate(dps)]
    (d / "iterations.jsonl").write_text("\n".join(lines) + "\n")


def test_the_same_runs_agree_and_a_moved_estimate_kind_or_missing_run_does_not(tmp_path, capsys):
    main = _tool().main
    a, b = tmp_path / "a", tmp_path / "b"
    _run(a, "gear/000", [(-2.5, 2.0, 0.7), (-0.08, -0.06, -0.2)])
    _run(b, "gear/000", [(-2.5, 2.0, 0.7), (-0.08, -0.06, -0.2)])
    assert main([str(a), str(b)]) == 0
    assert "1 of 1 runs agree" in capsys.readouterr().out

    _run(a, "key/000", [(1.0, 0.0, 0.0)])
    _run(b, "key/000", [(1.0003, 0.0, 0.0)])  # 0.3 um: beyond the 4 decimals the loop prints
    assert main([str(a), str(b)]) == 1
    assert main([str(a), str(b), "--tol-mm", "1e-3"]) == 0

    _run(a, "block/000", [(1.0, 0.0, 0.0)], kind="full")
    _run(b, "block/000", [(1.0, 0.0, 0.0)], kind="ambiguous")
    _run(a, "washer/000", [(1.0, 0.0, 0.0)])
    capsys.readouterr()
    assert main([str(a), str(b), "--tol-mm", "1e-3"]) == 1
    out = capsys.readouterr().out
    assert "DIFFER" in out and "missing in" in out and "2 of 4 runs agree" in out


def test_a_folder_without_runs_is_one_sentence(tmp_path, capsys):
    assert _tool().main([str(tmp_path / "none"), str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("compare_runs: no iterations.jsonl below") and err.count("\n") == 1
