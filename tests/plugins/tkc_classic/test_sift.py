"""Dense SIFT: the OpenCV pooling equals kornia's reference DenseSIFTDescriptor."""
from __future__ import annotations

import numpy as np
import pytest
import torch
from hypothesis import given, settings, strategies as st
from kornia.feature import DenseSIFTDescriptor

from tkc.errors import ConfigError
from tkc_classic.sift import DenseSift, dense_sift


def _planes(seed: int, n: int = 2, h: int = 70, w: int = 90) -> torch.Tensor:
    """Smooth random planes with a flat square (zero gradients: an all-zero histogram) and an edge."""
    g = torch.Generator().manual_seed(seed)
    x = torch.nn.functional.avg_pool2d(torch.rand(n, 1, h, w, generator=g), 3, 1, 1)
    x[0, :, 10:40, 10:40] = 0.5
    x[-1, :, :, w // 2:] += 0.3
    return x


def _reference(bin_size: int, stride: int, rootsift: bool = True) -> DenseSIFTDescriptor:
    return DenseSIFTDescriptor(spatial_bin_size=bin_size, stride=stride, padding=(bin_size * 3 + 1) // 2,
                               rootsift=rootsift)


@settings(max_examples=25, deadline=None)
@given(bin_size=st.integers(2, 9), stride=st.integers(1, 8), rootsift=st.booleans(), seed=st.integers(0, 1000))
def test_dense_sift_equals_kornia(bin_size: int, stride: int, rootsift: bool, seed: int) -> None:
    ref = _reference(bin_size, stride, rootsift)
    x = _planes(seed)
    with torch.inference_mode():
        want, got = ref(x), dense_sift(ref, x)
    assert got.shape == want.shape
    assert torch.allclose(got, want, atol=2e-6, rtol=0)


def test_flat_plane_gives_kornias_constant_descriptor() -> None:
    ref = _reference(6, 4)
    x = torch.full((1, 1, 60, 60), 0.25)
    with torch.inference_mode():
        want, got = ref(x), dense_sift(ref, x)
    assert torch.allclose(got, want, atol=1e-7)
    assert torch.allclose(got, torch.full_like(got, ref.eps ** 0.5))  # sqrt(0 + eps): no direction


def test_descriptor_pooling_options_agree_on_an_image() -> None:
    rng = np.random.default_rng(3)
    img = (rng.random((96, 128, 3)) * 255).astype(np.uint8)
    fast = DenseSift(pooling="opencv").describe_one(img)
    slow = DenseSift(pooling="kornia").describe_one(img)
    assert fast.desc.shape == slow.desc.shape == (384, *fast.grid_shape)
    assert torch.allclose(fast.desc, slow.desc, atol=2e-6)
    assert torch.equal(fast.u, slow.u) and torch.equal(fast.v, slow.v)


def test_too_small_an_image_raises_like_kornia() -> None:
    ref = DenseSIFTDescriptor(spatial_bin_size=8, stride=4, padding=0)  # tkc pads by half a patch: never this small
    x = torch.rand(1, 1, 12, 12)
    with pytest.raises(RuntimeError):
        ref(x)
    with pytest.raises(RuntimeError, match="too small for dense SIFT"):
        dense_sift(ref, x)


def test_unknown_pooling_is_refused() -> None:
    with pytest.raises(ConfigError, match="pooling"):
        DenseSift(pooling="fft")
