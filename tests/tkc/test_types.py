"""DenseDescriptors' similarity helpers, which correspondence strategies rely on."""
from __future__ import annotations

import numpy as np
import torch

from tkc.types import DenseDescriptors


def test_dot_and_norms_against_the_plain_maths():
    desc = torch.randn(5, 3, 4, generator=torch.Generator().manual_seed(0))
    d = DenseDescriptors(desc, torch.arange(4.0) * 10, torch.arange(3.0) * 10, (30, 40))
    q = d.at(np.array([[10.0, 20.0], [31.0, 1.0]]))
    assert torch.equal(q[0], desc[:, 2, 1]) and torch.equal(q[1], desc[:, 0, 3])
    torch.testing.assert_close(d.dot(q), q @ desc.reshape(5, 12))
    torch.testing.assert_close(d.norms(), desc.reshape(5, 12).norm(dim=0))
    assert d.norms() is d.norms()  # cached: a goal's lengths are computed once
    assert d.channels == 5 and d.grid_shape == (3, 4)


def test_dot_accepts_half_precision_maps():
    desc = torch.randn(8, 2, 2).bfloat16()
    d = DenseDescriptors(desc, torch.arange(2.0), torch.arange(2.0), (2, 2))
    out = d.dot(torch.ones(1, 8))
    assert out.dtype == torch.float32
    torch.testing.assert_close(out[0], desc.float().sum(0).reshape(4))
