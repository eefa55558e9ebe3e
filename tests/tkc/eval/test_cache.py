"""tkc.eval.cache: the matches cache (whole or absent) and predictions.csv (written, read back)."""
from __future__ import annotations

import math

import numpy as np
import pytest

from tkc.eval.cache import MatchesCache, read_predictions, write_predictions


def test_a_cache_entry_reads_back_and_is_replaced_whole(tmp_path):
    cache = MatchesCache(tmp_path / "c")
    first = {"current_uv": np.arange(12.0).reshape(2, 3, 2), "scores": np.ones((2, 3))}
    p = cache.save("k", first)
    assert p == tmp_path / "c" / "matches-k.npz"
    got = cache.load("k")
    assert set(got) == {"current_uv", "scores"} and np.array_equal(got["current_uv"], first["current_uv"])
    cache.save("k", {"scores": np.zeros((2, 3))})
    assert set(cache.load("k")) == {"scores"}  # the new entry, not a merge
    assert [f.name for f in (tmp_path / "c").iterdir()] == ["matches-k.npz"]  # no temporary file left


def test_a_failed_save_leaves_the_old_entry_and_no_temporary_file(tmp_path):
    cache = MatchesCache(tmp_path)
    cache.save("k", {"scores": np.ones(3)})

    class Unsavable:
        def __array__(self, *a, **k):
            raise RuntimeError("disk went away")

    with pytest.raises(RuntimeError, match="disk went away"):
        cache.save("k", {"scores": Unsavable()})
    assert np.array_equal(cache.load("k")["scores"], np.ones(3))
    assert [f.name for f in tmp_path.iterdir()] == ["matches-k.npz"]


def test_no_root_caches_nothing_and_a_damaged_entry_is_a_miss(tmp_path):
    assert MatchesCache(None).save("k", {"a": np.ones(1)}) is None and MatchesCache(None).load("k") is None
    (tmp_path / "matches-bad.npz").write_bytes(b"not a zip")
    assert MatchesCache(tmp_path).load("bad") is None


def test_predictions_read_back_with_empty_numbers_as_nan(tmp_path):
    rows = [{"trial": 0, "image": "images/0.png", "true_x_mm": 1.0, "true_z_mm": 0.5, "true_theta_deg": 0.0,
             "x_mm": 1.1, "z_mm": 0.4, "theta_deg": 0.1, "error_mm": 0.141421, "error_deg": 0.1, "residual_mm": "",
             "used": 2, "confident": True, "kind": "full", "min_score": 0.9},
            {"trial": 1, "image": "images/1.png", "true_x_mm": 2.0, "true_z_mm": 0.0, "true_theta_deg": 1.0,
             "x_mm": "", "z_mm": "", "theta_deg": "", "error_mm": "", "error_deg": "", "residual_mm": "",
             "used": 0, "confident": False, "kind": "refused", "min_score": ""}]
    write_predictions(tmp_path / "predictions.csv", rows)
    got = read_predictions(tmp_path / "predictions.csv")
    assert [r["trial"] for r in got] == [0, 1]
    assert got[0]["x_mm"] == pytest.approx(1.1) and math.isnan(got[0]["residual_mm"]) and got[0]["confident"] is True
    assert math.isnan(got[1]["x_mm"]) and math.isnan(got[1]["error_mm"]) and got[1]["confident"] is False
    assert got[1]["kind"] == "refused"
