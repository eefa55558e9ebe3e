"""Paths stay inside: outputs are never written through a symbolic link inside the output folder,
and paths read from datasets and demonstrations lie inside their folder. Real symlinks, the real
commands in-process (``tkc.cli.main``); each asserts the exit code, the one sentence, and that
nothing outside was written or deleted."""
from __future__ import annotations

import csv
import json
import os
import shutil
from pathlib import Path

import pytest
from fault_helpers import assert_files_parse, one_error_line, run_tkc_inprocess as tkc


@pytest.fixture(scope="module")
def base(tmp_path_factory):
    root = tmp_path_factory.mktemp("paths")
    rc, _, err = tkc(["run", "task=gear", "loop.max_iters=1", f"hydra.run.dir={root / 'good'}"])
    assert rc == 0, err
    rc, _, err = tkc(["dataset", root / "ds", "-n", "2", "--progress", "false"])
    assert rc == 0, err
    return root


def tree(d: Path) -> dict[str, bytes]:
    return {str(p.relative_to(d)): p.read_bytes() for p in sorted(d.rglob("*")) if p.is_file()}


LINK = "is a symbolic link"


@pytest.mark.parametrize("name", ["images", "demo", "matches"])
def test_a_symlinked_folder_in_a_run_folder_is_refused_before_the_run(tmp_path, capsys, name):
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    run = tmp_path / "run"
    run.mkdir()
    (run / name).symlink_to(elsewhere)
    rc, _, err = tkc(["run", "task=gear", "loop.max_iters=1", f"hydra.run.dir={run}"], capsys)
    assert rc == 2
    assert one_error_line(err) == (f"{str(run / name)!r} is a symbolic link (to {str(elsewhere)!r}); tkc writes only "
                                   f"inside its output folder and never through a link: remove the link or choose "
                                   f"another folder")
    assert list(elsewhere.iterdir()) == []
    assert not (run / "iterations.jsonl").exists()


@pytest.mark.parametrize("name", ["summary.json.tmp", "summary.json", "config.yaml"])
def test_a_planted_link_at_an_output_file_is_never_followed(tmp_path, capsys, name):
    """Before: a planted ``RUN/summary.json.tmp`` link received the summary and summary.json became
    that link. Now the temporary name is unique (O_EXCL) and the file is replaced, not written through."""
    target = tmp_path / "target.txt"
    target.write_text("precious")
    run = tmp_path / "run"
    run.mkdir()
    (run / name).symlink_to(target)
    rc, _, err = tkc(["run", "task=gear", "loop.max_iters=1", f"hydra.run.dir={run}"], capsys)
    assert rc == 0, err
    assert target.read_text() == "precious"
    assert not (run / "summary.json").is_symlink() and json.loads((run / "summary.json").read_text())["iterations"] == 1
    if name != "summary.json.tmp":
        assert not (run / name).is_symlink()


def test_a_symlinked_figures_folder_of_an_eval_job_is_refused(tmp_path, capsys, base):
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    job = tmp_path / "ev"
    job.mkdir()
    (job / "figures").symlink_to(elsewhere)
    rc, _, err = tkc(["eval", f"dataset={base / 'ds'}", f"hydra.run.dir={job}"], capsys)
    assert rc == 2
    assert one_error_line(err).startswith(f"{str(job / 'figures')!r} {LINK} (to {str(elsewhere)!r})")
    assert list(elsewhere.iterdir()) == []


@pytest.mark.parametrize("what", ["images", "demo", "trials.csv", "loop"])
def test_dataset_overwrite_never_deletes_or_writes_through_a_link(tmp_path, capsys, base, what):
    """Before: ``--overwrite`` with ``D/images`` a symlink wrote into the link's target; a symlink
    loop deleted the old dataset and then failed."""
    ds = tmp_path / "ds"
    shutil.copytree(base / "ds", ds)
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    (elsewhere / "keep.png").write_bytes(b"x")
    name = "images" if what == "loop" else what
    if what == "trials.csv":
        (elsewhere / "trials.csv").write_text("precious")
    else:
        shutil.rmtree(ds / name)
    if what == "loop":
        (ds / name).symlink_to(ds / name)  # images -> images
    elif what == "trials.csv":
        (ds / name).unlink()
        (ds / name).symlink_to(elsewhere / "trials.csv")
    else:
        (ds / name).symlink_to(elsewhere)
    before, outside = tree(ds), tree(elsewhere)
    rc, _, err = tkc(["dataset", ds, "-n", "2", "--overwrite", "--progress", "false"], capsys)
    assert rc == 2
    msg = one_error_line(err)
    assert msg.startswith(f"{str(ds / name)!r} {LINK}") and msg.endswith("remove the link or choose another folder")
    assert tree(ds) == before and tree(elsewhere) == outside  # the old dataset kept, nothing outside touched
    assert (ds / name).is_symlink()


@pytest.mark.parametrize("image", ["/etc/hostname", "../outside.png", "images/../../outside.png"])
def test_a_dataset_image_outside_its_folder_is_refused(tmp_path, capsys, base, image):
    ds = tmp_path / "in" / "ds"
    shutil.copytree(base / "ds", ds)
    shutil.copy(ds / "images" / "000000.png", tmp_path / "in" / "outside.png")
    rows = list(csv.reader((ds / "trials.csv").open()))
    rows[1][1] = image
    with (ds / "trials.csv").open("w", newline="") as f:
        csv.writer(f).writerows(rows)
    rc, _, err = tkc(["eval", f"dataset={ds}", f"hydra.run.dir={tmp_path / 'ev'}"], capsys)
    assert rc == 2
    assert one_error_line(err) == (f"{str(ds / 'trials.csv')!r} line 2: column 'image' holds {image!r}; expected a path "
                                   f"inside the dataset folder such as 'images/000000.png' (an absolute path or '..' is "
                                   f"refused: a file named there must lie inside that folder)")


@pytest.mark.parametrize("key,value", [("image", "/etc/hostname"), ("image", "../goal.png"),
                                       ("background", "../../x.png")])
def test_a_demonstration_image_outside_its_folder_is_refused(tmp_path, capsys, base, key, value):
    demo = tmp_path / "in" / "demo"
    shutil.copytree(base / "good" / "demo", demo)
    shutil.copy(demo / "goal.png", tmp_path / "in" / "goal.png")
    meta = json.loads((demo / "demo.json").read_text())
    meta[key] = value
    (demo / "demo.json").write_text(json.dumps(meta))
    run = tmp_path / "out" / "run"
    rc, _, err = tkc(["run", f"task.demo={demo}", "loop.max_iters=1", f"hydra.run.dir={run}"], capsys)
    assert rc == 2
    assert one_error_line(err) == (f"{str(demo / 'demo.json')!r}: \"{key}\" holds {value!r}; expected the file name of a "
                                   f"PNG next to demo.json, e.g. \"goal.png\" (an absolute path or '..' is refused: a "
                                   f"file named there must lie inside that folder)")
    assert json.loads((run / "summary.json").read_text())["status"] == "error"
    assert_files_parse(tmp_path / "out")
