"""The four official DINO ViT backbones: architecture, checkpoint file and where to get it."""
from __future__ import annotations

from dataclasses import dataclass

DINO_URL = "https://dl.fbaipublicfiles.com/dino"


@dataclass(frozen=True)
class ViTSpec:
    """Architecture and weights of one DINO ViT backbone.

    Attributes:
        model: short name (``vits8``); the descriptor plugin is ``dino_<model>``.
        title: human name, e.g. ``ViT-S/8``.
        patch_size: patch side in pixels.
        embed_dim: token width D.
        depth: number of transformer blocks.
        num_heads: attention heads (head dim = D / heads).
        file_name: official checkpoint file name (also its name in the torch hub cache).
        md5_prefix: first hex digits of the official file's MD5 (integrity check after download).
        img_size: training resolution; ``pos_embed`` holds ``(img_size / patch)**2 + 1`` rows.
        mlp_ratio: MLP hidden width / D.
    """

    model: str
    title: str
    patch_size: int
    embed_dim: int
    depth: int
    num_heads: int
    file_name: str
    md5_prefix: str
    img_size: int = 224
    mlp_ratio: int = 4

    @property
    def url(self) -> str:
        """Official download URL (facebookresearch/dino)."""
        return f"{DINO_URL}/{self.file_name[:-4]}/{self.file_name}"

    @property
    def descriptor_name(self) -> str:
        return f"dino_{self.model}"

    @property
    def head_dim(self) -> int:
        return self.embed_dim // self.num_heads

    @property
    def grid_size(self) -> int:
        """Side of the trained positional-embedding grid (28 for ViT-S/8)."""
        return self.img_size // self.patch_size

    def describe(self) -> str:
        return f"{self.title} (patch {self.patch_size}, embed {self.embed_dim}, {self.depth} blocks)"


# MD5 prefixes as published in open-metric-learning's checkpoint table for these exact URLs.
SPECS: dict[str, ViTSpec] = {
    s.model: s
    for s in (
        ViTSpec("vits8", "ViT-S/8", 8, 384, 12, 6, "dino_deitsmall8_pretrain.pth", "230cd5"),
        ViTSpec("vits16", "ViT-S/16", 16, 384, 12, 6, "dino_deitsmall16_pretrain.pth", "cf0f22"),
        ViTSpec("vitb8", "ViT-B/8", 8, 768, 12, 12, "dino_vitbase8_pretrain.pth", "556550"),
        ViTSpec("vitb16", "ViT-B/16", 16, 768, 12, 12, "dino_vitbase16_pretrain.pth", "552daf"),
    )
}
