"""tkc report DIR --html: self-contained report.html of a run and of a sweep, checked as text and
rendered in headless Chromium (no console errors, the images decode, the table sorts).

Screenshots go to $TKC_SCREENSHOT_DIR when set (docs/img/ for the README:
``TKC_SCREENSHOT_DIR=docs/img pytest tests/tkc/test_report_html.py``), else to the test's tmp dir.
"""
from __future__ import annotations

import json
import os
import re
import shutil
from pathlib import Path

import pytest

from tkc.report_html import kind_of, render

CHROMIUM = ("/usr/bin/chromium", "/usr/bin/chromium-browser", "/usr/bin/google-chrome")
INSTALL = ("needs headless Chromium and Playwright's driver: apt-get install chromium && pip install playwright "
           "(the test uses the system Chromium, no browser download)")


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory):
    from tkc_testing import run_tkc

    d = tmp_path_factory.mktemp("html_run")
    p = run_tkc(["run", "task=gear", "seed=0", "hydra.run.dir=run"], cwd=d)
    assert p.returncode == 0, p.stderr
    return d / "run"


@pytest.fixture(scope="module")
def sweep_dir(tmp_path_factory):
    from tkc_testing import run_tkc

    d = tmp_path_factory.mktemp("html_sweep")
    p = run_tkc(["run", "-m", "task=gear,block", "seed=0", "loop.max_iters=2", "hydra.sweep.dir=sweep"], cwd=d)
    assert p.returncode == 0, p.stderr
    return d / "sweep"


def _shot_dir(tmp_path: Path) -> Path:
    d = Path(os.environ.get("TKC_SCREENSHOT_DIR") or tmp_path)
    d.mkdir(parents=True, exist_ok=True)
    return d


@pytest.fixture(scope="module")
def browser():
    exe = next((c for c in CHROMIUM if Path(c).is_file()), shutil.which("chromium"))
    try:
        from playwright.sync_api import sync_playwright
    except ImportError:
        pytest.skip(INSTALL)
    if not exe:
        pytest.skip(INSTALL)
    with sync_playwright() as p:
        b = p.chromium.launch(executable_path=exe, args=["--no-sandbox"])
        yield b
        b.close()


def _open(browser, path: Path, width: int = 1400, height: int = 1000):
    page = browser.new_page(viewport={"width": width, "height": height})
    errors: list[str] = []
    requests: list[str] = []
    page.on("console", lambda m: errors.append(m.text) if m.type == "error" else None)
    page.on("pageerror", lambda e: errors.append(str(e)))
    page.on("request", lambda r: requests.append(r.url))
    page.goto(path.resolve().as_uri())
    page.wait_for_load_state("load")
    return page, errors, requests


def _external(text: str) -> list[str]:
    return re.findall(r"""(?:src|href)=["'](?!data:|#)([^"']*)""", text)


def test_report_html_of_a_run_is_self_contained(run_dir, tkc_cli):
    p = tkc_cli(["report", str(run_dir), "--html"], cwd=run_dir.parent)
    assert p.returncode == 0, p.stderr
    out = run_dir / "report.html"
    assert p.stdout.strip() == f"report: {out}"
    text = out.read_text()
    records = [json.loads(x) for x in (run_dir / "iterations.jsonl").read_text().splitlines()]
    assert _external(text) == []  # every image inline, no script or stylesheet from elsewhere
    assert "http://" not in text.replace('xmlns="http://www.w3.org/2000/svg"', "") and "https://" not in text
    assert text.count('class="card" id="iter-') == len(records)
    # per iteration: the current image, the matches picture and the heatmaps; plus the goal
    assert text.count("data:image/") == 3 * len(records) + 1
    for r in records:
        assert f"{r['estimate_error_mm']:.3f} mm" in text and f'badge {r["action"]}' in text
    assert "|dP| estimated" in text and ">tau<" in text  # the plot's legend


@pytest.mark.slow  # subprocess: a tkc run and a browser
def test_run_report_in_chromium(run_dir, browser, tmp_path):
    from tkc.report_html import write_report

    out = write_report(run_dir)
    page, errors, requests = _open(browser, out)
    try:
        assert errors == []
        assert [u for u in requests if not u.startswith(("file:", "data:"))] == []  # no network
        widths = page.evaluate("Array.from(document.images).map(i => i.complete ? i.naturalWidth : 0)")
        n = len((run_dir / "iterations.jsonl").read_text().splitlines())
        assert len(widths) == 3 * n + 1 and min(widths) > 0  # every image decoded
        assert page.locator("svg g[id^=values] use").count() >= 2 * n  # |dP| and the true offset over iterations
        assert page.locator("#iterations .card").count() == n
        page.screenshot(path=str(_shot_dir(tmp_path) / "report_run.png"))
    finally:
        page.close()


@pytest.mark.slow  # a two-job sweep (~20 s here)
def test_sweep_report_in_chromium_table_sorts(sweep_dir, browser, tmp_path, tkc_cli):
    assert kind_of(sweep_dir) == "sweep"
    p = tkc_cli(["report", str(sweep_dir), "--html"], cwd=sweep_dir.parent)
    assert p.returncode == 0, p.stderr
    out = sweep_dir / "report.html"
    text = out.read_text()
    assert _external(text) == ["./0/report.html", "./1/report.html"]  # links to each job's own report (relative, ./)
    assert (sweep_dir / "0" / "report.html").is_file() and (sweep_dir / "1" / "report.html").is_file()
    page, errors, requests = _open(browser, out)
    try:
        assert errors == []
        table = page.locator("#table-run table")
        tasks = lambda: table.evaluate("t => Array.from(t.tBodies[0].rows).map(r => r.cells[0].textContent)")  # noqa: E731
        assert sorted(tasks()) == ["block", "gear"]
        header = table.locator("th").first
        header.click()
        assert tasks() == ["block", "gear"]
        header.click()
        assert tasks() == ["gear", "block"]
        # a numeric column sorts by value
        col = table.locator("th", has_text="final_error_mm_mean")
        col.click()
        vals = table.evaluate("t => Array.from(t.tBodies[0].rows).map(r => parseFloat(r.cells[%d].textContent))"
                              % table.locator("th").all_inner_texts().index("final_error_mm_mean"))
        assert vals == sorted(vals)
        widths = page.evaluate("Array.from(document.images).map(i => i.complete ? i.naturalWidth : 0)")
        assert len(widths) == 2 and min(widths) > 0  # each job's last matches picture
        assert page.locator("#jobs tbody tr").count() == 2
        page.screenshot(path=str(_shot_dir(tmp_path) / "report_sweep.png"))
        page.goto((sweep_dir / "0" / "report.html").resolve().as_uri())  # the job link opens that run's report
        assert page.locator("#iterations .card").count() >= 1 and errors == []
    finally:
        page.close()


def test_kind_of_and_bad_folders(tmp_path, run_dir, tkc_cli):
    assert kind_of(run_dir) == "run"
    (tmp_path / "empty").mkdir()
    p = tkc_cli(["report", str(tmp_path / "empty"), "--html"], cwd=tmp_path)
    assert p.returncode == 2 and "holds no run" in p.stderr and "Traceback" not in p.stderr


def test_eval_job_lists_its_worst_trials_first(tmp_path):
    job = tmp_path / "job"
    (job / "figures").mkdir(parents=True)
    import numpy as np

    from tkc.demo import write_image

    for t in (0, 3, 7):
        write_image(job / "figures" / f"trial_{t:06d}_matches.png", np.full((8, 16, 3), 30 * t, np.uint8))
    (job / "summary.json").write_text(json.dumps({
        "kind": "eval", "status": "ok", "n": 3, "d_error_mm": 0.5, "gross_mm": 2.0, "dataset_task": "gear",
        "figures": [f"figures/trial_{t:06d}_matches.png" for t in (0, 3, 7)], "choices": {"descriptor": "sift"}}))
    (job / "predictions.csv").write_text("trial,error_mm,error_deg\n0,0.1,0.2\n3,2.5,1.0\n7,0.4,0.1\n")
    text = render(job)
    order = [int(m) for m in re.findall(r"<h3>trial (\d+) — error", text)]
    assert order == [3, 7, 0]
    rows = re.findall(r"<tr><td[^>]*>(\d+)</td>", text.split('id="trials"')[1])
    assert rows == ["3", "7", "0"]  # the trials table starts worst first too


def _marks(svg: str, prefix: str) -> list[int]:
    """The number of marks (``<use>``) in each group of the SVG whose id starts with ``prefix``."""
    import xml.etree.ElementTree as ET

    ns = "{http://www.w3.org/2000/svg}"
    return [len(list(g.iter(ns + "use"))) for g in ET.fromstring(svg).iter(ns + "g")
            if g.get("id", "").startswith(prefix)]


def test_eval_sweep_report_pools_trials_per_configuration(tmp_path):
    for job, desc, errs in (("0", "sift", [0.1, 0.3, 2.5]), ("1", "ncc", [0.2, 0.2])):
        d = tmp_path / job
        d.mkdir()
        (d / "summary.json").write_text(json.dumps({
            "kind": "eval", "status": "ok", "n": len(errs), "gross_mm": 2.0, "dataset": "ds", "dataset_task": "gear",
            "choices": {"task": "gear", "descriptor": desc, "correspondence": "argmax", "solver": "ransac"},
            "overrides": [f"descriptor={desc}"], "figures": []}))
        (d / "predictions.csv").write_text("trial,error_mm,error_deg\n" + "".join(f"{i},{e},0.1\n" for i, e in enumerate(errs)))
    assert kind_of(tmp_path) == "sweep"
    text = render(tmp_path)
    table = text.split('id="table-eval"')[1].split("</table>")[0]
    assert table.count("<tr>") == 3  # header + two configurations
    assert ">sift<" in table and ">ncc<" in table
    svg = text.split("Error distribution per configuration</h3>")[1].split("</svg>")[0] + "</svg>"
    assert sum(_marks(svg, "values")) == 5 and len(_marks(svg, "box")) == 2  # every trial, a box per configuration
    assert (tmp_path / "0" / "report.html").is_file()  # each job's own report, linked
    assert 'href="./0/report.html"' in text  # a relative link tkc wrote, URL-quoted behind ./


# ---- report.html embeds only what it wrote (untrusted records) ------------------------------------

@pytest.fixture
def small_run(tmp_path):
    from fault_helpers import run_tkc_inprocess

    rc, _, err = run_tkc_inprocess(["run", "task=gear", "loop.max_iters=2", "loop.tau_mm=0.0001",
                                    f"hydra.run.dir={tmp_path / 'run'}"])
    assert rc == 0, err
    return tmp_path / "run"


def _secret_png(path: Path) -> str:
    """A PNG outside the run folder; returns the base64 text its embedding would contain."""
    import base64

    import numpy as np

    from tkc.demo import write_image

    write_image(path, np.full((7, 9, 3), 123, np.uint8))
    return base64.b64encode(path.read_bytes()).decode("ascii")[:60]


@pytest.mark.parametrize("how", ["absolute", "dotdot", "symlink"])
def test_a_record_naming_a_file_outside_the_run_folder_is_not_embedded(small_run, tmp_path, capsys, how):
    """Before: an ``"image": "/abs/path"`` (or ``../x``) in iterations.jsonl was base64-embedded."""
    secret = _secret_png(tmp_path / "secret.png")
    log = small_run / "iterations.jsonl"
    recs = [json.loads(line) for line in log.read_text().splitlines()]
    if how == "absolute":
        recs[0]["image"] = str(tmp_path / "secret.png")
    elif how == "dotdot":
        recs[0]["image"] = "../secret.png"
    else:  # a link inside the run folder that points out of it
        (small_run / "images" / "iter_000.png").unlink()
        (small_run / "images" / "iter_000.png").symlink_to(tmp_path / "secret.png")
    log.write_text("".join(json.dumps(r) + "\n" for r in recs))
    capsys.readouterr()
    text = render(small_run)
    assert secret not in text
    named = recs[0].get("image", "images/iter_000.png")
    assert capsys.readouterr().err == (f"tkc report: warning: left out the image {named!r} named in "
                                       f"{str(small_run / 'iterations.jsonl')!r}: not a file inside {str(small_run)!r} "
                                       f"(only images inside the folder are embedded)\n")
    assert text.count("<img ") >= 3  # the run's own images are still there (goal, iteration 1, matches)


def test_a_job_folder_named_like_a_script_link_never_becomes_one(small_run, tmp_path):
    """Before: a job folder ``javascript:alert(1)`` became ``<a href="javascript:alert(1)/report.html">``."""
    from tkc.report_html import write_report

    sweep = tmp_path / "sweep"
    sweep.mkdir()
    shutil.copytree(small_run, sweep / "javascript:alert(1)")
    shutil.copytree(small_run, sweep / "0")
    text = write_report(sweep).read_text()
    hrefs = re.findall(r'href="([^"]*)"', text)
    assert "./javascript%3Aalert%281%29/report.html" in hrefs and "./0/report.html" in hrefs
    assert all(h.startswith(("./", "#")) for h in hrefs), hrefs
    assert "javascript:" not in "".join(hrefs) and "#job-javascript%3Aalert%281%29" in hrefs
    assert not _external(text.replace('href="./', 'href="#'))  # nothing else links out
