"""tkc_dino.vit: tkc's ViT on a tiny random backbone (shapes, the positional embedding, facets,
attention subsampling, the one-sentence errors); its equality with the reference is test_equivalence.py's."""
from __future__ import annotations

import pytest
import torch
from tkc.testing import assert_says
from tkc_dino.specs import ViTSpec
from tkc_dino.vit import FACETS, VisionTransformer

SPEC = ViTSpec("tiny", "ViT-T/4", patch_size=4, embed_dim=16, depth=3, num_heads=2, file_name="tiny.pth",
               md5_prefix="00", img_size=16)


@pytest.fixture(scope="module")
def vit():
    torch.manual_seed(0)
    m = VisionTransformer(SPEC).eval()
    return m


def _images(h=16, w=24, b=2):
    return torch.randn(b, 3, h, w, generator=torch.Generator().manual_seed(1))


def test_the_state_dict_has_the_official_key_layout(vit):
    keys = set(vit.state_dict())
    assert {"cls_token", "pos_embed", "patch_embed.proj.weight", "blocks.0.attn.qkv.weight", "blocks.2.mlp.fc2.bias",
            "norm.weight"} <= keys
    assert vit.pos_embed.shape == (1, 4 * 4 + 1, 16)


def test_grid_of_an_input_at_a_stride(vit):
    assert vit.grid(16, 24, 4) == (4, 6)
    assert vit.grid(16, 24, 2) == (7, 11)  # overlapping patches


@torch.no_grad()
def test_the_trained_square_grid_keeps_its_embedding_and_others_are_interpolated(vit):
    assert vit.pos_embedding(16, 16, 4) is vit.pos_embed
    pe = vit.pos_embedding(16, 24, 4)
    assert pe.shape == (1, 1 + 4 * 6, 16)
    assert torch.equal(pe[:, 0], vit.pos_embed[:, 0])  # CLS's embedding is never interpolated
    assert vit.pos_embedding(16, 24, 4) is pe  # cached per size


@torch.no_grad()
@pytest.mark.parametrize("facet", FACETS)
def test_facet_shapes(vit, facet):
    out = vit.facet(_images(), layer=1, facet=facet, stride=4)
    t = 1 + 4 * 6
    assert out.shape == ((2, t, 16) if facet == "token" else (2, 2, t, 8))


@torch.no_grad()
def test_blocks_after_the_layer_do_not_change_its_facet():
    torch.manual_seed(0)
    m = VisionTransformer(SPEC).eval()
    x = _images()
    before = m.facet(x, 0, "key", 4)
    m.blocks[2].attn.qkv.weight.add_(1.0)
    assert torch.equal(m.facet(x, 0, "key", 4), before)
    m.blocks[0].norm1.weight.add_(1.0)
    assert not torch.allclose(m.facet(x, 0, "key", 4), before)


@torch.no_grad()
def test_the_token_facet_is_the_blocks_output_before_the_final_norm(vit):
    x = _images()
    t = vit.tokens(x, 4)
    want = vit.blocks[1](vit.blocks[0](t))
    assert torch.allclose(vit.facet(x, 1, "token", 4), want, atol=1e-6)
    assert vit(x).shape == (2, 16)


def test_kv_index_keeps_cls_and_every_nth_patch(vit):
    assert vit.kv_index(16, 24, 4, 1) is None
    assert vit.kv_index(16, 24, 4, 2).tolist() == [0, 1, 3, 5, 13, 15, 17]  # rows 0, 2 of 4 x 6, cols 0, 2, 4


@torch.no_grad()
def test_attending_to_every_token_by_index_is_the_exact_attention(vit):
    x = vit.tokens(_images(), 4)
    attn = vit.blocks[0].attn
    every = torch.arange(x.shape[1])
    assert torch.allclose(attn(x, every), attn(x), atol=1e-5)
    assert not torch.allclose(attn(x, vit.kv_index(16, 24, 4, 2)), attn(x), atol=1e-5)


def test_a_wrong_facet_or_layer_is_one_sentence(vit):
    with pytest.raises(ValueError) as e:
        vit.facet(_images(), 0, "keys", 4)
    assert_says(e, key="facet", value="'keys'", allowed="one of ('query', 'key', 'value', 'token')")
    with pytest.raises(ValueError, match="layer must be in 0..2, got 3"):
        vit.facet(_images(), 3, "key", 4)
