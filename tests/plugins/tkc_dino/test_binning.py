"""Factorised log-binning: LogBinnedDescriptors behaves exactly like the materialised 17*C map."""
from __future__ import annotations

import numpy as np
import pytest
import torch

from tkc.types import DenseDescriptors
from tkc_classic.argmax import ArgmaxCorrespondence
from tkc_dino.binning import BINS, LogBinnedDescriptors, log_bin


def _pair(c: int, h: int, w: int, seed: int = 0) -> tuple[LogBinnedDescriptors, DenseDescriptors]:
    g = torch.Generator().manual_seed(seed)
    base = torch.randn(c, h, w, generator=g)
    u = torch.arange(w, dtype=torch.float32) * 4 + 3.5
    v = torch.arange(h, dtype=torch.float32) * 4 + 3.5
    lazy = LogBinnedDescriptors(base, u, v, (4 * h + 8, 4 * w + 8))
    dense = DenseDescriptors(log_bin(base[None])[0], u, v, (4 * h + 8, 4 * w + 8))
    return lazy, dense


def test_bins_are_the_references_order():
    assert len(BINS) == 17
    assert BINS[:9] == tuple((0, dy, dx) for dy in (-1, 0, 1) for dx in (-1, 0, 1))
    assert (1, 0, 0) not in BINS and BINS[9] == (1, -3, -3) and BINS[-1] == (1, 3, 3)


@pytest.mark.parametrize("shape", [(8, 11, 13), (5, 1, 2), (3, 2, 7), (16, 4, 4)])
def test_factorised_binning_equals_the_materialised_map(shape):
    lazy, dense = _pair(*shape)
    c, h, w = shape
    assert lazy.grid_shape == dense.grid_shape == (h, w)
    assert lazy.channels == dense.channels == 17 * c
    assert lazy._desc is None  # nothing built yet
    uv = np.array([[3.5, 3.5], [4 * w - 0.5, 4 * h - 0.5], [2 * w, 2 * h]])
    assert torch.equal(lazy.at(uv), dense.at(uv))
    q = torch.randn(3, 17 * c, generator=torch.Generator().manual_seed(1))
    torch.testing.assert_close(lazy.dot(q), dense.dot(q), rtol=1e-5, atol=1e-5)
    torch.testing.assert_close(lazy.norms(), dense.norms(), rtol=1e-5, atol=1e-6)
    assert lazy._desc is None  # dot, norms and at never build the 17*C map
    assert torch.equal(lazy.desc, dense.desc)  # reading .desc builds exactly log_bin's map


def test_argmax_on_factorised_descriptors_matches_the_dense_path():
    goal_l, goal_d = _pair(24, 20, 30, seed=2)
    cur_base = torch.roll(goal_l.levels[0], shifts=(2, -3), dims=(1, 2)) + 0.05 * torch.randn(24, 20, 30)
    cur_l = LogBinnedDescriptors(cur_base, goal_l.u, goal_l.v, goal_l.image_size)
    cur_d = DenseDescriptors(log_bin(cur_base[None])[0], goal_l.u, goal_l.v, goal_l.image_size)
    uv = np.array([[43.5, 31.5], [83.5, 51.5], [63.5, 39.5]])  # cell centres
    m = ArgmaxCorrespondence(mutual=True)
    a, b = m.match(goal_l, cur_l, uv), m.match(goal_d, cur_d, uv)
    np.testing.assert_array_equal(a.current_uv, b.current_uv)
    np.testing.assert_allclose(a.scores, b.scores, atol=1e-5)
    np.testing.assert_array_equal(a.valid, b.valid)
    np.testing.assert_allclose(a.heatmaps, b.heatmaps, atol=1e-5)
    # the shift is found: goal cell (iy, ix) appears at (iy+2, ix-3)
    np.testing.assert_allclose(a.current_uv - uv, np.tile([-12.0, 8.0], (3, 1)), atol=1e-4)
    assert cur_l._desc is None and goal_l._desc is None


def test_descriptor_returns_factorised_maps_only_when_binning(make):
    img = (np.random.default_rng(0).uniform(0, 255, (48, 64, 3))).astype(np.uint8)
    binned = make(bin=True).describe([img])[0]
    plain = make(bin=False).describe([img])[0]
    assert isinstance(binned, LogBinnedDescriptors) and not isinstance(plain, LogBinnedDescriptors)
    assert torch.equal(binned.levels[0], plain.desc)
    assert torch.equal(binned.desc, log_bin(plain.desc[None])[0])
