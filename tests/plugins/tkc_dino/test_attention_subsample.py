"""``descriptor.attention_subsample``: the opt-in approximation attends to every n-th patch's
keys/values; it must equal that maths exactly, leave n = 1 the exact model, and be cheaper."""
from __future__ import annotations

import pytest
import torch

from tkc.errors import ConfigError
from tkc.testing import assert_says
from tkc_dino import bench
from tkc_dino.descriptor import DinoDescriptor
from tkc_dino.specs import ViTSpec
from tkc_dino.vit import VisionTransformer

TINY = ViTSpec("tiny8", "ViT-tiny/8", 8, 48, 4, 3, "tiny8.pth", "", img_size=64)


def _tiny(ref, **options) -> tuple[DinoDescriptor, dict]:
    sd = ref["state_dict"](8, 48, 4, 8, seed=5)
    vit = VisionTransformer(TINY)
    vit.load_state_dict(sd, strict=True)
    return DinoDescriptor.from_vit(vit, **options), sd


@pytest.mark.parametrize("facet", ["key", "token"])
@pytest.mark.parametrize("n", [2, 3])
def test_subsampled_attention_equals_its_maths(ref, image, facet, n):
    img = image(52, 76, seed=n)  # resized to 40x58 -> grid 9x13
    d, sd = _tiny(ref, layer=3, facet=facet, bin=False, load_size=40, attention_subsample=n)
    ours = d.describe_one(img)
    want, grid, _ = ref["descriptors"](sd, img, 3, 4, 3, facet, False, 40, subsample=n)
    assert grid == ours.grid_shape == (9, 13)
    torch.testing.assert_close(ours.desc.reshape(48, -1).T, want, rtol=1e-5, atol=1e-5)
    exact, _, _ = ref["descriptors"](sd, img, 3, 4, 3, facet, False, 40)
    assert not torch.allclose(want, exact, atol=1e-3)  # it is an approximation, not a no-op


def test_subsample_one_is_the_exact_model(ref, image):
    img = image(52, 76, seed=1)
    d, sd = _tiny(ref, layer=2, bin=True, load_size=40, attention_subsample=1)
    want, _, _ = ref["descriptors"](sd, img, 3, 4, 2, "key", True, 40)
    torch.testing.assert_close(d.describe_one(img).desc.reshape(17 * 48, -1).T, want, rtol=1e-5, atol=1e-5)


def test_kv_index_is_cls_plus_every_nth_patch():
    vit = VisionTransformer(TINY)
    assert vit.kv_index(40, 58, 4, 1) is None
    idx = vit.kv_index(40, 58, 4, 2)  # grid 9x13 -> rows 0,2,..,8 x cols 0,2,..,12
    assert idx[0] == 0 and len(idx) == 1 + 5 * 7
    assert idx[1:].tolist()[:8] == [1, 3, 5, 7, 9, 11, 13, 1 + 2 * 13]


@pytest.mark.parametrize("bad", [0, -1, 1.5, True, "2"])
def test_bad_subsample_is_one_sentence(ref, bad):
    with pytest.raises(ConfigError) as e:
        _tiny(ref, layer=3, attention_subsample=bad)
    assert_says(e, key="descriptor.attention_subsample", value=repr(bad) if isinstance(bad, str) else bad, allowed=">= 1")


def test_forward_cost_of_the_papers_configuration():
    c = bench.forward_cost("vits8", (240, 320))
    assert c["tokens"] == 4016
    # 9 full blocks + the facet's key projection; attention is 4 T^2 D per block
    assert c["attention_flop"] == 9 * 4 * 4016**2 * 384
    assert c["linear_flop"] == 9 * 2 * 4016 * 384 * 12 * 384 + 2 * 4016 * 384 * 384
    assert c["exps"] == 9 * 6 * 4016**2
    assert 3.4e11 < c["attention_flop"] + c["linear_flop"] < 3.6e11
