"""tkc's descriptors equal the reference maths (conftest.ref_descriptors) for the same random weights."""
from __future__ import annotations

import pytest
import torch

from tkc_dino.descriptor import DinoDescriptor
from tkc_dino.specs import ViTSpec
from tkc_dino.vit import VisionTransformer

# Same maths as ViT-S/8, small: patch 8, embed 48, 4 blocks, 3 heads, trained on 64x64 (8x8 grid).
TINY = ViTSpec("tiny8", "ViT-tiny/8", 8, 48, 4, 3, "tiny8.pth", "", img_size=64)


def tiny_descriptor(ref, seed: int = 0, spec: ViTSpec = TINY, **options) -> tuple[DinoDescriptor, dict]:
    sd = ref["state_dict"](spec.patch_size, spec.embed_dim, spec.depth, spec.grid_size, seed=seed)
    vit = VisionTransformer(spec)
    vit.load_state_dict(sd, strict=True)
    options.setdefault("layer", min(9, spec.depth - 1))
    return DinoDescriptor.from_vit(vit, **options), sd


def as_rows(desc: torch.Tensor) -> torch.Tensor:
    """``[C, h, w]`` -> ``[h*w, C]`` (the reference's patch order)."""
    return desc.reshape(desc.shape[0], -1).T


@pytest.mark.parametrize("facet", ["key", "query", "value", "token"])
@pytest.mark.parametrize("layer", [0, 2, 3])
def test_facets_and_layers_match_reference(ref, image, facet, layer):
    img = image(52, 76, seed=layer)  # non-square, resized to 40x58 -> grid 9x13
    d, sd = tiny_descriptor(ref, facet=facet, layer=layer, bin=False, load_size=40)
    ours = d.describe_one(img)
    want, grid, _ = ref["descriptors"](sd, img, 3, 4, layer, facet, False, 40)
    assert ours.grid_shape == grid == (9, 13)
    assert ours.desc.dtype == torch.float32
    assert ours.desc.shape[0] == 48
    torch.testing.assert_close(as_rows(ours.desc), want, rtol=1e-5, atol=1e-5)


@pytest.mark.parametrize("facet,layer", [("key", 2), ("token", 3), ("value", 1)])
def test_log_binning_matches_reference(ref, image, facet, layer):
    img = image(60, 44, seed=3)  # portrait: short side 44 -> 40, long int(40*60/44) = 54
    d, sd = tiny_descriptor(ref, facet=facet, layer=layer, bin=True, load_size=40)
    ours = d.describe_one(img)
    want, grid, resized = ref["descriptors"](sd, img, 3, 4, layer, facet, True, 40)
    assert resized == (54, 40) and grid == (12, 9) == ours.grid_shape
    assert ours.desc.shape[0] == 17 * 48 == want.shape[1]
    torch.testing.assert_close(as_rows(ours.desc), want, rtol=1e-5, atol=1e-5)


def test_trained_grid_square_input_uses_pos_embed_unchanged(ref, image):
    # 64x64 at stride 8 gives the trained 8x8 grid: the reference skips interpolation
    img = image(64, 64, seed=5)
    d, sd = tiny_descriptor(ref, stride=8, load_size=None, bin=False)
    want, grid, _ = ref["descriptors"](sd, img, 3, 8, 3, "key", False, None)
    torch.testing.assert_close(as_rows(d.describe_one(img).desc), want, rtol=1e-5, atol=1e-5)
    assert grid == (8, 8)


def test_scale_factor_interpolation_differs_from_size(ref):
    """The +0.1 scale-factor call is not the same as size=(h, w): equivalence depends on it."""
    vit = VisionTransformer(TINY)
    vit.load_state_dict(ref["state_dict"](8, 48, 4, 8), strict=True)
    with torch.no_grad():
        ours = vit.pos_embedding(224, 298, 4)[:, 1:]
        grid = vit.pos_embed[:, 1:].reshape(1, 8, 8, 48).permute(0, 3, 1, 2)
        by_size = torch.nn.functional.interpolate(grid, size=(55, 73), mode="bicubic", align_corners=False)
    by_size = by_size.permute(0, 2, 3, 1).reshape(1, -1, 48)
    assert ours.shape == by_size.shape == (1, 55 * 73, 48)
    assert (ours - by_size).abs().max() > 1e-3


@pytest.mark.slow  # full-size ViT-S/8 twice
def test_sensor_image_at_default_settings(ref, image):
    """240x320 -> 224x298 -> 55x73 grid, layer 3 key, binned: the paper's pipeline on a small ViT."""
    img = image(240, 320, seed=7)
    d, sd = tiny_descriptor(ref, layer=3)  # defaults: stride 4, load_size 224, key, bin
    ours = d.describe_one(img)
    want, grid, resized = ref["descriptors"](sd, img, 3, 4, 3, "key", True, 224)
    assert resized == (224, 298) and grid == (55, 73) == ours.grid_shape
    torch.testing.assert_close(as_rows(ours.desc), want, rtol=1e-5, atol=1e-5)


@pytest.mark.slow  # full-size ViT-S/8 twice
def test_full_size_vits8_matches_reference(ref, image):
    """ViT-S/8 at full size (embed 384, 6 heads, 12 blocks), layer 9 key, stride 4, on a smaller image."""
    from tkc_dino.specs import SPECS

    img = image(120, 160, seed=11)
    d, sd = tiny_descriptor(ref, spec=SPECS["vits8"], seed=1, bin=False, load_size=112)
    ours = d.describe_one(img)
    want, grid, _ = ref["descriptors"](sd, img, 6, 4, 9, "key", False, 112)
    assert ours.desc.shape == (384, 27, 36) and grid == (27, 36)
    torch.testing.assert_close(as_rows(ours.desc), want, rtol=1e-5, atol=2e-5)


@pytest.mark.slow
def test_full_size_vits8_paper_configuration_matches_reference(ref, image):
    """The paper's exact configuration: ViT-S/8, 240x320 -> 224x298, stride 4, layer 9 key (~30 s)."""
    from tkc_dino.specs import SPECS

    img = image(240, 320, seed=11)
    d, sd = tiny_descriptor(ref, spec=SPECS["vits8"], seed=1, bin=False)
    ours = d.describe_one(img)
    want, grid, _ = ref["descriptors"](sd, img, 6, 4, 9, "key", False, 224)
    assert ours.desc.shape == (384, 55, 73)
    torch.testing.assert_close(as_rows(ours.desc), want, rtol=1e-5, atol=2e-5)


def test_bf16_agrees_with_fp32(ref, image):
    img = image(120, 160, seed=2)
    d32, _ = tiny_descriptor(ref, load_size=112)
    d16, _ = tiny_descriptor(ref, load_size=112, dtype="bf16")
    a, b = d32.describe_one(img).desc, d16.describe_one(img).desc
    assert b.dtype == torch.float32 and b.shape == a.shape
    cos = torch.nn.functional.cosine_similarity(a.flatten(1), b.flatten(1), dim=0)
    assert cos.mean() > 0.99
    assert not torch.equal(a, b)  # it really ran in bf16
