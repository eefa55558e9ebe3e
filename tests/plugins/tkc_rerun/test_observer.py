"""viz=rerun: a run and an eval job recorded to .rrd and read back with rerun's own reader."""
from __future__ import annotations

import json
import subprocess
import sys
from collections import defaultdict

import numpy as np
import pytest

NEEDS = 'needs the rerun SDK: pip install rerun-sdk (tkc\'s "viz" extra)'


def read_rrd(path):
    """entity path -> list of (timeline value or None for static, record batch row) from rerun's reader."""
    from rerun.chunk import RrdReader

    out = defaultdict(list)
    for chunk in RrdReader(path).stream():
        b = chunk.to_record_batch()
        cols = {n: b.column(n).to_pylist() for n in b.schema.names if n != "log_time" and not n.startswith("rerun.")}
        time = next((cols[t] for t in ("iteration", "trial") if t in cols), [None] * b.num_rows)
        for i in range(b.num_rows):
            out[chunk.entity_path].append((time[i], {k: v[i] for k, v in cols.items()}))
    return out


def _text(row):
    t = row.get("TextLog:text")
    return (t[0] if t else "") if isinstance(t, list) else (t or "")


def _texts(rows):
    return [_text(r) for _, r in rows]


@pytest.mark.slow  # subprocess
def test_without_the_sdk_viz_rerun_says_what_to_install(tmp_path):
    code = ("import sys\n"
            "class Block:\n"
            "    def find_spec(self, name, path=None, target=None):\n"
            "        if name == 'rerun' or name.startswith('rerun.'): raise ImportError('no rerun')\n"
            "sys.meta_path.insert(0, Block())\n"
            "from tkc.cli import main\n"
            "sys.exit(main(['run', 'viz=rerun', 'hydra.run.dir=out']))\n")
    p = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, capture_output=True, text=True, timeout=300)
    assert p.returncode == 2, p.stderr
    assert "Traceback" not in p.stderr
    lines = [ln for ln in p.stderr.splitlines() if ln.strip()]
    assert lines[-1] == 'tkc: error: viz=rerun needs the rerun SDK, which is not installed: pip install rerun-sdk (tkc\'s "viz" extra)'
    assert not (tmp_path / "out" / "iterations.jsonl").exists()  # refused before the loop started


def test_a_run_recorded_to_rrd_has_one_frame_per_iteration(tmp_path, tkc_cli):
    pytest.importorskip("rerun", reason=NEEDS)
    rrd = tmp_path / "gear.rrd"
    p = tkc_cli(["run", "task=gear", "seed=0", "viz=rerun", f"viz.save={rrd}", "hydra.run.dir=run"], cwd=tmp_path)
    assert p.returncode == 0, p.stderr
    assert f"viz: rerun -> {rrd}" in p.stderr
    s = json.loads((tmp_path / "run" / "summary.json").read_text())
    records = [json.loads(x) for x in (tmp_path / "run" / "iterations.jsonl").read_text().splitlines()]
    n = s["iterations"]
    assert n == len(records) >= 2
    ent = read_rrd(rrd)
    for e in ("/goal/image", "/goal/keypoints"):
        assert [t for t, _ in ent[e]] == [None], e  # static
    per_iter = ["/current/image", "/current/keypoints", "/current/flow", "/pair/image", "/pair/matches",
                "/dP/estimated/x_mm", "/dP/estimated/z_mm", "/dP/estimated/theta_deg", "/dP/true/x_mm",
                "/norm/estimated", "/norm/true", "/norm/tau", "/error/estimate_mm", "/heatmaps/kp_00",
                "/surface/points", "/contact/press_depth_mm", "/contact/area_mm2"]
    for e in per_iter:
        assert [t for t, _ in ent[e]] == list(range(n)), e
    k = len(records[0]["scores"])
    assert len([e for e in ent if e.startswith("/heatmaps/kp_")]) == k
    for (t, row), r in zip(ent["/dP/estimated/x_mm"], records):
        assert row["Scalars:scalars"] == [pytest.approx(r["displacement"]["x_mm"])]
    for (t, row), r in zip(ent["/contact/press_depth_mm"], records):  # the gel surface beside the images
        assert row["Scalars:scalars"] == [pytest.approx(r["press_depth_mm"], abs=1e-3)]
    for t, row in ent["/surface/points"]:
        pts = np.asarray(row["Points3D:positions"])
        peak = 5 * records[t]["press_depth_mm"]  # heights x viz.surface_scale, every 2nd pixel (may miss the peak)
        assert pts.shape == (120 * 160, 3) and 0.9 * peak < pts[:, 2].max() <= peak + 1e-3
    for (t, row), r in zip(ent["/norm/true"], records):
        assert row["Scalars:scalars"][0] == pytest.approx(np.hypot(r["true_offset"]["x_mm"], r["true_offset"]["z_mm"]), abs=1e-3)
    assert all(row["Scalars:scalars"] == [0.25] for _, row in ent["/norm/tau"])
    # a strip per match, coloured by score; pairs the fit did not use are grey
    for (t, row), r in zip(ent["/pair/matches"], records):
        strips, colours = row["LineStrips2D:strips"], row["LineStrips2D:colors"]
        assert len(strips) == len(colours) == k
        grey = [c == 0x969696FF for c in colours]
        assert grey == [not u for u in r["used"]], (t, colours)
    # the command sent and the result, in the text log
    log = _texts(ent["/log"])
    shifts = [r for r in records if r["action"] == "shift"]
    assert sum("release, shift" in x for x in log if x) == len(shifts)
    assert any(x and x.startswith("result: converged, success=True") for x in log)
    assert [t for t, _ in ent["/command/x_mm"]] == [r["iteration"] for r in shifts]


def test_a_refusal_is_logged_with_its_reason(tmp_path, tkc_cli):
    pytest.importorskip("rerun", reason=NEEDS)
    rrd = tmp_path / "r.rrd"
    p = tkc_cli(["run", "task=gear", "seed=0", "safety.max_step_mm=0.5", "viz=rerun", f"viz.save={rrd}",
                 "hydra.run.dir=run"], cwd=tmp_path)
    assert p.returncode == 2
    ent = read_rrd(rrd)
    refused = [(t, row) for t, row in ent["/log"] if _text(row).startswith("iter 0: refused")]
    assert len(refused) == 1 and "max_step_mm" in _text(refused[0][1])
    assert refused[0][1]["TextLog:level"] in ("ERROR", ["ERROR"])
    assert "/command/x_mm" not in ent


def test_without_save_or_display_the_recording_goes_into_the_run_folder(tmp_path, tkc_cli):
    pytest.importorskip("rerun", reason=NEEDS)
    env = {"DISPLAY": "", "WAYLAND_DISPLAY": ""}
    p = tkc_cli(["run", "task=block", "seed=0", "viz=rerun", "loop.max_iters=1", "hydra.run.dir=run"], cwd=tmp_path, env=env)
    assert p.returncode == 0, p.stderr
    rrd = tmp_path / "run" / "recording.rrd"
    assert "no display" in p.stderr and rrd.is_file()
    assert [t for t, _ in read_rrd(rrd)["/current/image"]] == [0]


@pytest.mark.slow  # a dataset and an eval job in subprocesses (~25 s here)
def test_eval_records_a_timeline_of_trials(tmp_path, tkc_cli):
    pytest.importorskip("rerun", reason=NEEDS)
    p = tkc_cli(["dataset", "ds", "--task", "block", "--trials", "4"], cwd=tmp_path)
    assert p.returncode == 0, p.stderr
    rrd = tmp_path / "eval.rrd"
    p = tkc_cli(["eval", "dataset=ds", "task=block", "eval.cache_dir=null", "viz=rerun", f"viz.save={rrd}",
                 "hydra.run.dir=job"], cwd=tmp_path)
    assert p.returncode == 0, p.stderr
    ent = read_rrd(rrd)
    for e in ("/current/image", "/pair/matches", "/error/trial_mm", "/dP/true/x_mm", "/dP/estimated/x_mm"):
        assert [t for t, _ in ent[e]] == [0, 1, 2, 3], e
    import csv

    with open(tmp_path / "job" / "predictions.csv") as f:
        errors = [float(r["error_mm"]) for r in csv.DictReader(f)]
    got = [row["Scalars:scalars"][0] for _, row in ent["/error/trial_mm"]]
    assert got == pytest.approx(errors, abs=1e-4)
    assert any(x.startswith("result: ") and "d_error" in x for x in _texts(ent["/log"]))


def test_outliers_are_grey_and_inliers_coloured_by_score(tmp_path):
    pytest.importorskip("rerun", reason=NEEDS)
    from tkc_rerun.observer import RerunObserver

    from tkc import events as ev
    from tkc.types import Estimate, Matches, Pose2D
    from tkc.viz import score_colour

    img = np.zeros((40, 60, 3), np.uint8)
    m = Matches(np.array([[5.0, 5], [20, 10], [30, 30]]), np.array([[6.0, 5], [21, 11], [50, 2]]),
                np.array([1.0, 0.75, 0.9]), heatmaps=np.random.default_rng(0).random((3, 4, 6)),
                valid=np.array([True, True, True]))
    est = Estimate(m, Pose2D(1, 0, 0), Pose2D(-1, 0, 0), Pose2D(1, 0, 0), 0.1, used=np.array([True, True, False]))
    est.inliers = np.array([True, False, False])  # the fit's inliers win over `used`
    obs = RerunObserver(save=str(tmp_path / "u.rrd"))
    events = ev.Observers([obs])
    events.emit(ev.Estimated(3, img, est, goal=img, truth=Pose2D(-1.1, 0, 0), tau_mm=0.25))
    events.close()
    ent = read_rrd(tmp_path / "u.rrd")
    (t, row), = ent["/pair/matches"]
    def rgba(c):
        return (c[0] << 24) | (c[1] << 16) | (c[2] << 8) | 255
    assert t == 3 and row["LineStrips2D:colors"] == [rgba(score_colour(1.0)), 0x969696FF, 0x969696FF]
    assert row["LineStrips2D:strips"][0] == [[5.5, 5.5], [66.5, 5.5]]  # goal | current, pixel centres
    labels = row["LineStrips2D:labels"]
    assert labels[0] == "0: 1.00" and labels[2] == "2: 0.90 outlier"
    assert sorted(e for e in ent if e.startswith("/heatmaps/")) == ["/heatmaps/kp_00", "/heatmaps/kp_01", "/heatmaps/kp_02"]
    (_, err), = ent["/error/estimate_mm"]
    assert err["Scalars:scalars"][0] == pytest.approx(0.1)


def test_connect_must_be_host_port(tmp_path, tkc_cli):
    pytest.importorskip("rerun", reason=NEEDS)
    from tkc_rerun.observer import _grpc_url

    assert _grpc_url("10.0.0.2:9876") == "rerun+http://10.0.0.2:9876/proxy"
    p = tkc_cli(["run", "viz=rerun", "viz.connect=localhost", "hydra.run.dir=run"], cwd=tmp_path)
    assert p.returncode == 2 and "viz.connect must be HOST:PORT" in p.stderr and "Traceback" not in p.stderr
