"""The realism check: rendered calibration balls vs the 24 real presses, sensor statistics."""
from __future__ import annotations

import pytest

from tkc_sim import check


@pytest.fixture(scope="module")
def ball():
    return check.ball_metrics(keep=1, every=2)[0]


def test_ball_presses_match_the_real_images_within_the_documented_bounds(ball):
    bad = [b for b in check.check_bounds(ball) if b.startswith("balls.")]
    assert not bad, bad
    # the model explains the contact: far better than the bare background and than the raw table
    assert ball["balls.mae_contact"] < 0.65 * ball["balls.mae_contact_background"]
    assert ball["balls.mae_frame"] < 0.5 * ball["balls.mae_frame_raw"]
    # the package's file stores red and blue swapped; using it as stored is much worse
    assert ball["balls.mae_contact_unswapped"] > 2 * ball["balls.mae_contact"]
    # contact colour ranges: the right signs, >= half the real negative and 40 % of the positive swing
    for ch in "RGB":
        (rlo, rhi), (slo, shi) = ball[f"balls.range_real_{ch}"], ball[f"balls.range_sim_{ch}"]
        assert slo < 0 < shi and slo < 0.5 * rlo and shi > 0.4 * rhi


def test_sensor_statistics_within_bounds():
    m, pics = check.sensor_metrics(None)
    bad = [b for b in check.check_bounds(m) if b.startswith(("noise.", "background."))]
    assert not bad, bad
    assert pics[0].shape == (240, 640, 3)


def test_sim_check_command_writes_picture_and_metrics(tmp_path, monkeypatch):
    monkeypatch.setattr(check, "cost_metrics", lambda n=10: ({"cost.render_ms": 10.0, "cost.capture_ms": 20.0}, []))
    out, js = tmp_path / "c.png", tmp_path / "c.json"
    rc = check.main(["--out", str(out), "--json", str(js), "--real", str(tmp_path), "--every", "8"])
    assert rc == 0 and out.stat().st_size > 10_000 and '"balls.mae_contact"' in js.read_text()
