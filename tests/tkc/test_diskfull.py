"""A full disk: a real small filesystem (a tmpfs mounted for the test; skipped with the reason
where the test cannot mount one). Each case asserts one sentence naming the folder and what was
kept, exit 2, no temporary file left behind, and that every file left parses (no torn last line
in iterations.jsonl or trials.csv, no half PNG)."""
from __future__ import annotations

import os
import re
import shutil
import subprocess
from pathlib import Path

import pytest
from fault_helpers import assert_files_parse, one_error_line, run_tkc_inprocess as tkc


def _mount(d: Path, size: str) -> None:
    d.mkdir(parents=True)
    if os.geteuid() != 0:
        pytest.skip("needs root to mount a small tmpfs (mount -t tmpfs -o size=1m tmpfs DIR)")
    r = subprocess.run(["mount", "-t", "tmpfs", "-o", f"size={size}", "tmpfs", str(d)], capture_output=True, text=True)
    if r.returncode != 0:
        pytest.skip(f"cannot mount a tmpfs here ({r.stderr.strip() or r.returncode}); the full-disk cases need one")


@pytest.fixture
def small_disk(tmp_path):
    """``make(size)`` -> a folder on a fresh tmpfs of that size (unmounted at the end)."""
    mounted = []

    def make(size: str = "1m") -> Path:
        d = tmp_path / f"disk{len(mounted)}"
        _mount(d, size)
        mounted.append(d)
        return d

    yield make
    for d in mounted:
        subprocess.run(["umount", "-l", str(d)], capture_output=True)


def fill(d: Path) -> None:
    """Fill the filesystem of ``d`` to the last byte."""
    fd = os.open(d / "filler", os.O_WRONLY | os.O_CREAT)
    try:
        for chunk in (65536, 4096, 1):
            try:
                while True:
                    os.write(fd, b"\0" * chunk)
            except OSError:
                pass
    finally:
        os.close(fd)


def no_temporaries(d: Path) -> None:
    left = [p for p in d.rglob("*") if ".tmp" in p.name]
    assert not left, left


@pytest.mark.parametrize("size", ["1m", "3m"])
def test_a_run_on_a_full_disk(small_disk, capsys, size):
    run = small_disk(size) / "run"
    rc, _, err = tkc(["run", "task=gear", "loop.max_iters=8", "loop.tau_mm=0.0001", "loop.tau_deg=0.0001",
                      f"hydra.run.dir={run}"], capsys)
    assert rc == 2, err
    msg = one_error_line(err)
    m = re.fullmatch(rf"no space left on the disk of {re.escape(repr(str(run)))} \(No space left on device\); "
                     rf"(\d+) record\(s\) kept(, no summary.json)?; free some space or choose another hydra.run.dir", msg)
    assert m, msg
    kept = int(m.group(1))
    log = run / "iterations.jsonl"
    assert (len(log.read_text().splitlines()) if log.exists() else 0) == kept  # whole records only
    no_temporaries(run)
    assert_files_parse(run)
    if (run / "summary.json").exists():
        import json

        s = json.loads((run / "summary.json").read_text())
        assert s["status"] == "error" and s["error"] == msg and s["error_type"] == "DiskFull"


def test_a_dataset_on_a_full_disk_is_a_valid_dataset_of_what_fit(small_disk, capsys):
    from tkc.eval.dataset import read_dataset

    ds = small_disk("2m") / "ds"
    rc, _, err = tkc(["dataset", ds, "-n", "200", "--progress", "false"], capsys)
    assert rc == 2, err
    msg = one_error_line(err)
    n = len(read_dataset(ds))
    assert msg == (f"no space left on the disk of {str(ds)!r} (No space left on device); {n} trial(s) kept, a valid "
                   f"dataset of those; free some space or give another dataset folder")
    assert n >= 1
    assert sorted(p.name for p in (ds / "images").iterdir()) == [f"{i:06d}.png" for i in range(n)]
    no_temporaries(ds)
    assert_files_parse(ds)


@pytest.mark.parametrize("html", [False, True], ids=["tables", "html"])
def test_tkc_report_on_a_full_disk(small_disk, tmp_path, capsys, html):
    """Before: "(a bug; please report it)" and a report.html.tmp left behind."""
    rc, _, err = tkc(["run", "-m", "task=gear", "seed=0,1", "loop.max_iters=1", f"hydra.sweep.dir={tmp_path / 'sw'}"],
                     capsys)
    assert rc == 0, err
    sweep = small_disk("4m") / "sw"
    shutil.copytree(tmp_path / "sw", sweep, ignore=shutil.ignore_patterns("*.png"))  # the records, not the pictures
    for p in ("results.csv", "table.csv", "table.md", "errors.png"):
        (sweep / p).unlink(missing_ok=True)
    fill(sweep.parent)
    rc, _, err = tkc(["report", sweep, *(["--html"] if html else [])], capsys)
    assert rc == 2, err
    msg = one_error_line(err)
    what = "no report.html written; free some space or give another --out" if html else \
        "the tables are whole or absent; free some space or give another --out"
    assert msg == f"no space left on the disk of {str(sweep)!r} (No space left on device); {what}"
    no_temporaries(sweep)
    assert_files_parse(sweep)
