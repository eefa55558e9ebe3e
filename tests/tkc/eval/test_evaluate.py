"""tkc eval on synthetic datasets whose ground truth is exact."""
import csv
import json

import numpy as np
import pytest

from tkc.eval.dataset import read_dataset
from tkc.eval.evaluate import evaluate, rescore, sample_indices, true_current_uv
from tkc.eval.metrics import summarize
from tkc.testing import assert_says
from tkc_testing import compose


def _cfg(tmp_path, *overrides):
    # the synthetic datasets have the two KEYPOINTS only: no task-proposed extras
    return compose([f"eval.cache_dir={tmp_path / 'cache'}", "eval.figures=2", "++task.pipeline.extra_keypoints=0",
                    *overrides], config_name="eval")


@pytest.mark.slow  # end-to-end eval
def test_sift_on_exact_warps_is_accurate_and_writes_the_job_folder(tmp_path, syn_dataset):
    ds = read_dataset(syn_dataset)
    s = evaluate(_cfg(tmp_path), ds, tmp_path / "job", extra={"choices": {"descriptor": "sift"}, "overrides": []})
    assert s["kind"] == "eval" and s["n"] == 6 and s["cache"] == "miss"
    assert s["d_error_mm"] < 0.3 and s["gross_failure_rate"] == 0.0 and s["angle_error_deg"] < 2.0
    assert s["choices"]["task"] == "syn"  # the dataset's task, whatever the task default
    rows = list(csv.DictReader((tmp_path / "job" / "predictions.csv").open()))
    assert len(rows) == 6
    err = np.array([float(r["error_mm"]) for r in rows])
    recomputed = np.hypot([float(r["x_mm"]) - float(r["true_x_mm"]) for r in rows],
                          [float(r["z_mm"]) - float(r["true_z_mm"]) for r in rows])
    assert err == pytest.approx(recomputed, abs=1e-4)
    assert s["d_error_mm"] == pytest.approx(err.mean(), abs=1e-4)
    assert json.loads((tmp_path / "job" / "summary.json").read_text())["d_error_mm"] == s["d_error_mm"]
    from tkc.demo import read_image

    figs = sorted(p.name for p in (tmp_path / "job" / "figures").iterdir())
    # the 2 sampled trials (first, last) and the 2 worst, each as matches + heatmaps
    assert {"trial_000000_heatmaps.png", "trial_000000_matches.png",
            "trial_000005_heatmaps.png", "trial_000005_matches.png"} <= set(figs) and len(figs) <= 8
    assert all(f.endswith(("_matches.png", "_heatmaps.png")) for f in figs)
    assert read_image(tmp_path / "job" / "figures" / "trial_000000_matches.png").shape == (2 * 240 + 22, 4 * 320, 3)
    assert read_image(tmp_path / "job" / "figures" / "trial_000000_heatmaps.png").shape == (240, 2 * 320, 3)
    assert read_image(tmp_path / "job" / "errors.png").shape[2] == 3


@pytest.mark.slow  # end-to-end eval
def test_cache_hit_does_not_recompute_descriptors(tmp_path, syn_dataset, monkeypatch):
    ds = read_dataset(syn_dataset)
    first = evaluate(_cfg(tmp_path, "solver=rigid"), ds, tmp_path / "a")
    from tkc_classic.sift import DenseSift

    calls = []
    orig = DenseSift.describe
    monkeypatch.setattr(DenseSift, "describe", lambda self, images: calls.append(len(images)) or orig(self, images))
    second = evaluate(_cfg(tmp_path, "solver=two_point"), ds, tmp_path / "b")
    assert second["cache"] == "hit"
    assert calls == [1]  # only the goal image
    assert second["d_error_mm"] == pytest.approx(first["d_error_mm"], abs=1e-6)  # K=2: rigid == two_point
    calls.clear()
    third = evaluate(_cfg(tmp_path, "descriptor.stride=8"), ds, tmp_path / "c")  # another descriptor config
    assert third["cache"] == "miss" and sum(calls) == 1 + len(ds)


@pytest.mark.slow  # end-to-end eval
def test_registration_baseline_is_exact_on_pure_warps(tmp_path, syn_dataset):
    s = evaluate(_cfg(tmp_path, "descriptor=ncc", "correspondence=ecc"), read_dataset(syn_dataset), tmp_path / "j")
    assert s["d_error_mm"] < 0.05 and s["angle_error_deg"] < 0.2
    # ecc has no heatmaps: only the match pictures
    figs = {p.name for p in (tmp_path / "j" / "figures").iterdir()}
    assert {"trial_000000_matches.png", "trial_000005_matches.png"} <= figs and len(figs) <= 4
    assert not any("heatmaps" in f for f in figs)


@pytest.mark.slow  # end-to-end eval
def test_rescore_changes_only_the_threshold_metrics(tmp_path, syn_dataset):
    s = evaluate(_cfg(tmp_path), read_dataset(syn_dataset), tmp_path / "j")
    rows = list(csv.DictReader((tmp_path / "j" / "predictions.csv").open()))
    err = np.array([float(r["error_mm"]) for r in rows])
    thr = float(np.median(err))
    r = rescore(tmp_path / "j", thr)
    assert r["gross_mm"] == pytest.approx(thr, abs=1e-5) and r["gross_failure_rate"] == pytest.approx(summarize(err, None, thr)["gross_failure_rate"])
    assert r["d_error_mm"] == pytest.approx(s["d_error_mm"], abs=1e-4)


def test_two_point_with_three_keypoints_fails_before_matching(tmp_path, syn_dataset):
    from tkc.errors import ConfigError

    cfg = _cfg(tmp_path, "solver=two_point", "eval.keypoints_uv=[[100,80],[220,150],[160,60]]")
    with pytest.raises(ConfigError) as e:
        evaluate(cfg, read_dataset(syn_dataset), tmp_path / "j")
    assert_says(e, says=["two_point needs exactly 2 keypoints", "3"])
    assert not (tmp_path / "cache").exists()


def test_truth_locations_follow_the_convention(syn_dataset):
    ds = read_dataset(syn_dataset)
    from tkc.types import Pose2D

    assert true_current_uv(Pose2D(), ds.demo.keypoints_uv, ds.demo.calibration) == pytest.approx(ds.demo.keypoints_uv)
    # gripper 1 mm to +x of the demonstrated grasp: the object appears 1 mm to -x (image left)
    uv = true_current_uv(Pose2D(1.0, 0.0, 0.0), ds.demo.keypoints_uv, ds.demo.calibration)
    assert uv[:, 0] - ds.demo.keypoints_uv[:, 0] == pytest.approx(-1.0 / ds.demo.calibration.mm_per_px[0])


def test_sample_indices():
    assert sample_indices(10, 4) == [0, 3, 6, 9]
    assert sample_indices(2, 5) == [0, 1]
    assert sample_indices(0, 3) == [] and sample_indices(5, 0) == []


def test_visible_metrics():
    from tkc.eval.evaluate import visible_metrics

    m = visible_metrics(np.array([1.0, 3.0, 5.0]), np.array([True, False, True]))
    assert m["visible_rate"] == pytest.approx(2 / 3, abs=1e-4) and m["d_error_visible_mm"] == pytest.approx(3.0)
    assert np.isnan(visible_metrics(np.array([1.0]), np.array([False]))["d_error_visible_mm"])


@pytest.mark.slow  # end-to-end eval
def test_keypoints_leaving_the_image_are_counted(tmp_path, make_syn):
    # +-9 mm moves the keypoints (u = 100, 220; v = 80, 150) out of the 320x240 view in some trials
    ds = read_dataset(make_syn(tmp_path / "far", n=8, range_mm=9.0, theta_deg=0.0))
    s = evaluate(_cfg(tmp_path, "descriptor=ncc", "correspondence=ecc"), ds, tmp_path / "j")
    rows = list(csv.DictReader((tmp_path / "j" / "predictions.csv").open()))
    vis = [r["visible"] == "True" for r in rows]
    assert 0 < sum(vis) < len(vis)
    assert s["visible_rate"] == pytest.approx(sum(vis) / len(vis), abs=1e-4)


@pytest.mark.slow  # end-to-end eval
def test_the_contact_stages_are_evaluated_on_the_trials_real_images(tmp_path):
    # offline, the contact registration/refinement/verification sees each trial's own image (the
    # cached matches are an input of the same pipeline), exactly as `tkc run` would
    from tkc.eval.generate import generate

    generate(compose(["task=block", "seed=3"]), tmp_path / "ds", 10, 5.0, 0.0, progress="false", echo=lambda *_: None)
    ds = read_dataset(tmp_path / "ds")
    on = evaluate(_cfg(tmp_path, "task=block"), ds, tmp_path / "on")
    off = evaluate(_cfg(tmp_path, "task=block", "pipeline.contact=false"), ds, tmp_path / "off")
    rows_on = list(csv.DictReader((tmp_path / "on" / "predictions.csv").open()))
    assert {r["kind"] for r in rows_on} <= {"full", "partial", "ambiguous", "refused"}
    full = [r for r in rows_on if r["kind"] == "full"]
    assert len(full) >= 5 and max(float(r["error_mm"]) for r in full) < 0.2
    assert on["d_error_mm"] < off["d_error_mm"]
