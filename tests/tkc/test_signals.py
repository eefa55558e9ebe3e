"""Every signal a person or a scheduler sends ends a command the same way: real ``tkc`` processes,
real signals (SIGINT, SIGTERM, SIGHUP), sent once the process has written a record.

Each asserts exit 128 + N, one line on stderr naming the signal, ``summary.json`` with status
``interrupted`` and the signal, the records kept, the devices released (the ``with sensor,
robot:`` exits ran: a ``sitecustomize`` in the child notes each ``disconnect``), and that every
file left behind parses. A run killed with SIGKILL (records, no summary) is reported by ``tkc
report`` as ``killed`` and never rewritten.
"""
from __future__ import annotations

import csv
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from fault_helpers import assert_files_parse, one_error_line

pytestmark = pytest.mark.slow  # real tkc processes

TKC = str(Path(sys.executable).with_name("tkc"))

#: notes each device release of the child in $TKC_RELEASED (instrumentation only: the devices are real)
SITECUSTOMIZE = '''
import os
if os.environ.get("TKC_RELEASED"):
    from tkc_sim.robot import SimRobot
    from tkc_sim.sensor import SimSensor

    def noted(cls):
        orig = cls.disconnect

        def disconnect(self, *a, **kw):
            with open(os.environ["TKC_RELEASED"], "a") as f:
                f.write(cls.__name__ + "\\n")
            return orig(self, *a, **kw)
        cls.disconnect = disconnect

    noted(SimRobot)
    noted(SimSensor)
'''


def start(args: list[str], cwd: Path) -> subprocess.Popen:
    site = cwd / "site"
    site.mkdir(exist_ok=True)
    (site / "sitecustomize.py").write_text(SITECUSTOMIZE)
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(site), os.environ.get("PYTHONPATH", "")]),
           "TKC_RELEASED": str(cwd / "released.txt"), "HYDRA_FULL_ERROR": "0"}
    return subprocess.Popen([TKC, *args], cwd=cwd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env,
                            start_new_session=True)  # its own session: a SIGHUP here reaches only it


def wait_for(p: subprocess.Popen, cond, timeout: float = 240) -> None:
    t0 = time.monotonic()
    while not cond():
        if p.poll() is not None:
            out, err = p.communicate()
            raise AssertionError(f"tkc ended (rc {p.returncode}) before the signal:\n{out}\n{err}")
        assert time.monotonic() - t0 < timeout, "timed out waiting for the process"
        time.sleep(0.05)


def lines(path: Path) -> int:
    try:
        return len([s for s in path.read_text().splitlines() if s.strip()])
    except OSError:
        return 0


def finish(p: subprocess.Popen) -> tuple[int, str, str]:
    out, err = p.communicate(timeout=240)
    return p.returncode, out, err


def summary(d: Path) -> dict:
    return json.loads((d / "summary.json").read_text())


RUN = ["run", "task=gear", "loop.max_iters=40", "loop.tau_mm=0.0001", "loop.tau_deg=0.0001", "hydra.run.dir=out"]


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGHUP, signal.SIGINT], ids=lambda s: s.name)
def test_a_signal_during_a_run(tmp_path, sig):
    p = start(RUN, tmp_path)
    log = tmp_path / "out" / "iterations.jsonl"
    wait_for(p, lambda: lines(log) >= 1)
    p.send_signal(sig)
    rc, out, err = finish(p)
    assert rc == 128 + sig, err
    msg = one_error_line(err)
    kept = lines(log)
    by = "" if sig == signal.SIGINT else f" by {sig.name}"
    assert msg == f"interrupted{by} during iteration {kept}; {kept} record(s) kept in {str(tmp_path / 'out')!r}"
    s = summary(tmp_path / "out")
    assert s["status"] == "interrupted" and s["error"] == msg and s["signal"] == sig.name and s["success"] is False
    assert sorted((tmp_path / "released.txt").read_text().split()) == ["SimRobot", "SimSensor"]  # `with sensor, robot:`
    assert [json.loads(x)["iteration"] for x in log.read_text().splitlines()] == list(range(kept))
    assert_files_parse(tmp_path / "out")


def test_sigterm_during_dataset_generation(tmp_path):
    p = start(["dataset", "ds", "-n", "400", "--progress", "false"], tmp_path)
    wait_for(p, lambda: lines(tmp_path / "ds" / "trials.csv") >= 3)
    p.send_signal(signal.SIGTERM)
    rc, out, err = finish(p)
    assert rc == 143, err
    msg = one_error_line(err)
    from tkc.eval.dataset import read_dataset

    ds = read_dataset(tmp_path / "ds")
    assert msg == (f"interrupted by SIGTERM after {len(ds)} trial(s); 'ds' is a valid dataset of those (rerun with "
                   f"--overwrite for all 400)")
    assert sorted(p.name for p in (tmp_path / "ds" / "images").iterdir()) == [Path(t.image).name for t in ds.trials]
    assert_files_parse(tmp_path / "ds")


def test_sigterm_during_eval(tmp_path):
    from fault_helpers import run_tkc_inprocess

    rc, _, err = run_tkc_inprocess(["dataset", tmp_path / "ds", "-n", "40", "--progress", "false"])
    assert rc == 0, err
    p = start(["eval", "dataset=ds", "hydra.run.dir=ev"], tmp_path)
    wait_for(p, lambda: (tmp_path / "ev" / "config.yaml").exists())  # the job has started
    time.sleep(0.5)
    p.send_signal(signal.SIGTERM)
    rc, out, err = finish(p)
    assert rc == 143, err
    msg = one_error_line(err)
    assert msg == "interrupted by SIGTERM; what was written is kept in " + repr(str(tmp_path / "ev"))
    s = summary(tmp_path / "ev")
    assert s["status"] == "interrupted" and s["signal"] == "SIGTERM" and s["kind"] == "eval" and s["error"] == msg
    assert_files_parse(tmp_path / "ev")


def test_sighup_during_a_sweep_writes_its_tables(tmp_path):
    p = start(["run", "-m", "seed=0,1,2", "loop.max_iters=4", "loop.tau_mm=0.0001", "loop.tau_deg=0.0001",
               "hydra.sweep.dir=sw"], tmp_path)
    wait_for(p, lambda: lines(tmp_path / "sw" / "1" / "iterations.jsonl") >= 1)
    p.send_signal(signal.SIGHUP)
    rc, out, err = finish(p)
    assert rc == 129, err
    msg = one_error_line(err)
    assert msg.startswith("interrupted by SIGHUP during iteration ") and "the sweep's tables of 2 job(s) so far" in msg
    rows = list(csv.DictReader((tmp_path / "sw" / "results.csv").open()))
    assert [r["status"] for r in rows] == ["max_iters", "interrupted"]
    assert summary(tmp_path / "sw" / "1")["signal"] == "SIGHUP"
    assert not (tmp_path / "sw" / "2").exists()
    assert_files_parse(tmp_path / "sw")


def test_a_killed_run_is_reported_as_killed(tmp_path):
    """SIGKILL cannot be handled: the run folder keeps its records and has no summary.json; ``tkc
    report`` shows it as ``killed`` with a warning (before: dropped silently) and writes nothing into it."""
    p = start(["run", "-m", "seed=0", *RUN[1:-1], "hydra.sweep.dir=sw"], tmp_path)
    log = tmp_path / "sw" / "0" / "iterations.jsonl"
    wait_for(p, lambda: lines(log) >= 2)
    p.send_signal(signal.SIGKILL)
    p.communicate(timeout=60)
    kept = lines(log)
    before = sorted(x.name for x in (tmp_path / "sw" / "0").iterdir())
    r = subprocess.run([TKC, "report", "sw", "--no-plots"], cwd=tmp_path, capture_output=True, text=True, timeout=240)
    assert r.returncode == 0, r.stderr
    assert r.stderr.strip() == (f"tkc report: warning: 'sw/0' has {kept} record(s) but no summary.json (its run was "
                                f"killed); it is reported as killed")
    rows = list(csv.DictReader((tmp_path / "sw" / "results.csv").open()))
    assert [(r["job"], r["status"], r["iterations"]) for r in rows] == [("0", "killed", str(kept))]
    assert rows[0]["seed"] == "0" and rows[0]["task"] == "gear"
    assert sorted(x.name for x in (tmp_path / "sw" / "0").iterdir()) == before  # never rewritten
    assert not (tmp_path / "sw" / "0" / "summary.json").exists()
    r = subprocess.run([TKC, "report", "sw/0", "--html"], cwd=tmp_path, capture_output=True, text=True, timeout=240)
    assert r.returncode == 0, r.stderr
    assert "tkc run: gear — killed" in (tmp_path / "sw" / "0" / "report.html").read_text()
    assert not (tmp_path / "sw" / "0" / "summary.json").exists()


def test_a_killed_eval_job_is_reported_as_killed_and_never_rewritten(tmp_path):
    """A real ``tkc eval`` (a one-job sweep) SIGKILLed once it started: no summary.json, its
    config.yaml kept. ``tkc report`` (the tables), ``tkc report --html`` and a rerun into its folder
    all see it as ``killed``; none writes its summary (before: dropped from the tables silently, and
    a rerun overwrote it)."""
    from fault_helpers import run_tkc_inprocess

    rc, _, err = run_tkc_inprocess(["dataset", tmp_path / "ds", "-n", "6", "--progress", "false"])
    assert rc == 0, err
    p = start(["eval", "-m", "dataset=ds", "seed=0", "hydra.sweep.dir=sw"], tmp_path)
    job = tmp_path / "sw" / "0"
    wait_for(p, lambda: (job / "config.yaml").exists())  # the job has started
    p.send_signal(signal.SIGKILL)
    p.communicate(timeout=60)
    assert not (job / "summary.json").exists()
    before = {x.name: x.read_bytes() for x in job.iterdir() if x.is_file()}

    rc, out, err = run_tkc_inprocess(["report", tmp_path / "sw", "--no-plots"])
    assert rc == 0, err
    assert err.strip() == (f"tkc report: warning: {str(job)!r} is a tkc eval job without a summary.json (its process "
                           f"was killed); it is reported as killed")
    rows = list(csv.DictReader((tmp_path / "sw" / "results.csv").open()))
    assert [(r["job"], r["kind"], r["status"], r["seed"], r["task"]) for r in rows] == [("0", "eval", "killed", "0", "gear")]
    table = list(csv.DictReader((tmp_path / "sw" / "table.csv").open()))
    assert [(t["jobs"], t["failed"]) for t in table] == [("1", "1")]

    rc, _, err = run_tkc_inprocess(["eval", f"dataset={tmp_path / 'ds'}", f"hydra.run.dir={job}"])  # a rerun into it
    assert rc == 2
    assert one_error_line(err) == (f"the eval job folder {str(job)!r} holds an eval job that was killed (a config.yaml, "
                                   f"no summary.json); it is kept as it is: give a new hydra.run.dir or remove that "
                                   f"folder first")
    rc, _, err = run_tkc_inprocess(["report", job, "--html"])
    assert rc == 0, err
    assert "<title>tkc eval: gear contact/argmax/ransac — killed" in (job / "report.html").read_text()
    assert not (job / "summary.json").exists()
    ours = [n for n in before if n not in ("eval.log", ".tkc-lock")]  # Hydra's log and the lock's pid aside
    assert {n: (job / n).read_bytes() for n in ours} == {n: before[n] for n in ours} and "config.yaml" in ours
    assert_files_parse(tmp_path / "sw")


JOBLIB = ["run", "-m", "hydra/launcher=joblib", "hydra.launcher.n_jobs=2", "seed=0,1,2", *RUN[1:-1], "hydra.sweep.dir=sw"]


def _both_running(sw: Path):
    return lambda: lines(sw / "0" / "iterations.jsonl") >= 1 and lines(sw / "1" / "iterations.jsonl") >= 1


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGINT], ids=lambda s: s.name)  # SIGHUP: SIGTERM's path
def test_a_signal_to_a_joblib_sweep_interrupts_its_jobs_and_writes_the_tables(tmp_path, sig):
    """``hydra/launcher=joblib``: the signal reaches the launching process only (a scheduler's
    ``kill``); its jobs, in worker processes, end ``interrupted`` with the signal, the job not
    started is named, the tables are written, exit 128 + N, one line (before: the workers were
    killed, no summary, no table, a resource_tracker warning)."""
    pytest.importorskip("hydra_plugins.hydra_joblib_launcher", reason="pip install '.[sweeps]'")
    sw = tmp_path / "sw"
    p = start(JOBLIB, tmp_path)
    wait_for(p, _both_running(sw))
    p.send_signal(sig)
    rc, out, err = finish(p)
    assert rc == 128 + sig, err
    by = "" if sig == signal.SIGINT else f" by {sig.name}"
    assert one_error_line(err) == (f"interrupted{by}; job(s) 0, 1 interrupted, job(s) 2 not started; the sweep's "
                                   f"tables of 2 job(s) are in 'sw'")
    rows = list(csv.DictReader((sw / "results.csv").open()))
    assert [(r["job"], r["status"]) for r in rows] == [("0", "interrupted"), ("1", "interrupted")]
    for job in ("0", "1"):
        s = summary(sw / job)
        assert s["signal"] == sig.name and s["iterations"] == lines(sw / job / "iterations.jsonl") >= 1
    assert not (sw / "2").exists()
    assert_files_parse(sw)


def test_a_joblib_worker_killed_outright_ends_its_job_killed(tmp_path):
    """SIGKILL to the worker running job 0 (its pid is in the job folder's lock): the sweep ends
    with one sentence and exit 1; the tables are written with that job ``killed``."""
    pytest.importorskip("hydra_plugins.hydra_joblib_launcher", reason="pip install '.[sweeps]'")
    sw = tmp_path / "sw"
    p = start(JOBLIB, tmp_path)
    wait_for(p, _both_running(sw))
    worker = int((sw / "0" / ".tkc-lock").read_text())
    assert worker != p.pid
    os.kill(worker, signal.SIGKILL)
    rc, out, err = finish(p)
    assert rc == 1, err
    msg = one_error_line(err)
    assert msg.startswith("a worker process of the parallel launcher was killed outright (SIGKILL, out of memory, ...)")
    assert msg.endswith("the sweep's tables of 2 job(s) are in 'sw'; rerun the jobs left into a new hydra.sweep.dir")
    rows = {r["job"]: r["status"] for r in csv.DictReader((sw / "results.csv").open())}
    assert rows["0"] == "killed" and not (sw / "0" / "summary.json").exists()
    assert_files_parse(sw)
