"""2x2 eval sweeps through the real CLI with each launcher: one table with 4 configuration rows."""
import csv
import importlib.util
import os
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

import pytest

from tkc_testing import run_tkc

SWEEP = ["descriptor=sift,ncc", "solver=two_point,rigid", "eval.figures=1", "++task.pipeline.extra_keypoints=0"]


@pytest.fixture(scope="module")
def tiny(tmp_path_factory, make_syn):
    return make_syn(tmp_path_factory.mktemp("d") / "tiny", n=3, range_mm=1.0, small=True)


def _table(sweep_root: Path) -> tuple[Path, list[dict]]:
    tables = list(sweep_root.rglob("table.csv"))
    assert len(tables) == 1, tables
    return tables[0].parent, list(csv.DictReader(tables[0].open()))


def _check(sweep: Path, rows: list[dict]) -> None:
    assert len(rows) == 4
    assert {(r["descriptor"], r["solver"]) for r in rows} == {("sift", "two_point"), ("sift", "rigid"),
                                                              ("ncc", "two_point"), ("ncc", "rigid")}
    assert all(r["task"] == "syn" and r["n"] == "3" and float(r["d_error_mm"]) >= 0 for r in rows)
    md = (sweep / "table.md").read_text()
    assert md.count("| syn |") == 4 and "d_error_mm" in md
    assert (sweep / "errors.png").stat().st_size > 1000
    assert len(list(csv.DictReader((sweep / "results.csv").open()))) == 4


@pytest.mark.slow  # end-to-end eval sweep
def test_basic_launcher_2x2(tmp_path, tiny, capsys, monkeypatch):
    from tkc.cli import main  # in-process: the subprocess CLI is covered by the joblib test

    monkeypatch.chdir(tmp_path)
    rc = main(["eval", "-m", f"dataset={tiny}", f"eval.cache_dir={tmp_path / 'c'}", *SWEEP,
               f"hydra.sweep.dir={tmp_path / 'sweep'}"])
    out = capsys.readouterr()
    assert rc == 0, out.err[-2000:]
    sweep, rows = _table(tmp_path / "sweep")
    _check(sweep, rows)
    assert "sweep table:" in out.out
    # tkc report rebuilds the same table, and re-scores with another threshold without any model
    (sweep / "table.csv").unlink()
    assert main(["report", str(sweep), "--gross-mm", "0.001"]) == 0
    rows2 = list(csv.DictReader((sweep / "table.csv").open()))
    assert len(rows2) == 4 and all(float(x["gross_mm"]) == 0.001 for x in rows2)
    assert all(float(x["gross_failure_rate"]) == 1.0 for x in rows2 if float(x["median_mm"]) > 0.001)


def installed(module: str) -> bool:
    """Whether ``module`` can be imported (False also when its parent namespace is absent)."""
    try:
        return importlib.util.find_spec(module) is not None
    except ModuleNotFoundError:
        return False


@pytest.mark.skipif(not installed("hydra_plugins.hydra_joblib_launcher"),
                    reason="hydra-joblib-launcher is not installed: pip install '.[sweeps]'")
def test_joblib_launcher_2x2(tmp_path, tiny):
    r = run_tkc(["eval", "-m", "hydra/launcher=joblib", "hydra.launcher.n_jobs=2", f"dataset={tiny}",
                 f"eval.cache_dir={tmp_path / 'c'}", *SWEEP, f"hydra.sweep.dir={tmp_path / 'sweep'}"], cwd=tmp_path)
    assert r.returncode == 0, r.stderr[-2000:]
    sweep, rows = _table(tmp_path / "sweep")
    _check(sweep, rows)
    s = (sweep / "0" / "summary.json").read_text()
    assert "JoblibLauncher" in s  # job_info() records the multi-process launcher


def _ray_python() -> str | None:
    if installed("hydra_plugins.hydra_ray_launcher"):
        return sys.executable
    return os.environ.get("TKC_RAY_PYTHON")  # an interpreter of an env with tkc[ray]


@pytest.mark.skipif(_ray_python() is None,
                    reason="hydra-ray-launcher is not installed: pip install '.[ray]' (or set TKC_RAY_PYTHON)")
def test_ray_launcher_on_loopback_2x2(tmp_path, tiny):
    cmd = [_ray_python(), "-m", "tkc.cli", "eval", "-m", "hydra/launcher=ray",
           "+hydra.launcher.ray.init.num_cpus=2", "+hydra.launcher.ray.init._node_ip_address=127.0.0.1",
           "+hydra.launcher.ray.init.include_dashboard=false", f"dataset={tiny}", f"eval.cache_dir={tmp_path / 'c'}",
           *SWEEP, f"hydra.sweep.dir={tmp_path / 'sweep'}"]
    ray_tmp = tempfile.mkdtemp(prefix="tkcray", dir="/tmp")  # AF_UNIX socket paths must stay short
    env = {**os.environ, "RAY_USAGE_STATS_ENABLED": "0", "RAY_TMPDIR": ray_tmp}
    try:
        r = subprocess.run(cmd, cwd=tmp_path, env=env, capture_output=True, text=True, timeout=300)
    finally:
        shutil.rmtree(ray_tmp, ignore_errors=True)
    assert r.returncode == 0, (r.stdout + r.stderr)[-3000:]
    sweep, rows = _table(tmp_path / "sweep")
    _check(sweep, rows)
    assert "RayLauncher" in (sweep / "0" / "summary.json").read_text()


@pytest.mark.skipif(not installed("hydra_plugins.hydra_joblib_launcher"),
                    reason="hydra-joblib-launcher is not installed: pip install '.[sweeps]'")
def test_joblib_sweep_with_a_failed_job_exits_non_zero(tmp_path, tiny):
    # the job fails in a joblib worker process; the sweep still finishes its table and says so
    r = run_tkc(["eval", "-m", "hydra/launcher=joblib", "hydra.launcher.n_jobs=2", f"dataset={tiny}",
                 f"eval.cache_dir={tmp_path / 'c'}", "descriptor=sift", "descriptor.stride=4,0", "eval.figures=0",
                 "++task.pipeline.extra_keypoints=0", f"hydra.sweep.dir={tmp_path / 'sweep'}"], cwd=tmp_path)
    assert r.returncode == 1, r.stderr[-2000:]
    assert "stride" in r.stderr and "Traceback" not in r.stderr
    from tkc.sweep import failed_jobs

    failed = failed_jobs(tmp_path / "sweep")
    assert len(failed) == 1 and failed[0].startswith("1: ")
    assert (tmp_path / "sweep" / "table.md").is_file()


def test_failed_jobs_ignores_refusals_at_a_safety_bound(tmp_path):
    import json

    from tkc.sweep import failed_jobs

    for name, s in {"0": {"status": "converged"}, "1": {"status": "error", "error_type": "SafetyError", "error": "x"},
                    "2": {"status": "error", "error_type": "ConfigError", "error": "bad option"}}.items():
        (tmp_path / name).mkdir()
        (tmp_path / name / "summary.json").write_text(json.dumps(s))
    assert failed_jobs(tmp_path) == ["2: bad option"]
