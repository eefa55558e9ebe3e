"""tkc_dino.specs: the four official DINO backbones, their derived sizes and download URLs."""
from __future__ import annotations

import pytest
from tkc_dino.specs import DINO_URL, SPECS, ViTSpec


def test_the_four_official_backbones():
    assert sorted(SPECS) == ["vitb16", "vitb8", "vits16", "vits8"]
    for name, s in SPECS.items():
        assert s.model == name and s.descriptor_name == f"dino_{name}"
        assert s.embed_dim % s.num_heads == 0 and s.img_size % s.patch_size == 0


def test_vits8_derived_sizes_and_description():
    s = SPECS["vits8"]
    assert (s.head_dim, s.grid_size) == (64, 28)
    assert s.describe() == "ViT-S/8 (patch 8, embed 384, 12 blocks)"


@pytest.mark.parametrize("name, url", [
    ("vits8", "https://dl.fbaipublicfiles.com/dino/dino_deitsmall8_pretrain/dino_deitsmall8_pretrain.pth"),
    ("vitb16", "https://dl.fbaipublicfiles.com/dino/dino_vitbase16_pretrain/dino_vitbase16_pretrain.pth"),
])
def test_the_url_is_the_official_folder_and_file(name, url):
    assert SPECS[name].url == url
    assert url.startswith(DINO_URL)


def test_a_spec_is_frozen():
    s = ViTSpec("x", "X", 4, 32, 2, 4, "x.pth", "00")
    with pytest.raises(AttributeError):
        s.depth = 3  # type: ignore[misc]
    assert (s.img_size, s.mlp_ratio, s.grid_size, s.head_dim) == (224, 4, 56, 8)
