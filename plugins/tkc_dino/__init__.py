"""tkc_dino: DINO ViT dense descriptors (Amir et al.) with tkc's own ViT and official weights.

Plugins (group ``tkc.descriptor``): ``dino_vits8`` (the paper's), ``dino_vits16``, ``dino_vitb8``,
``dino_vitb16``. See docs/dino.md.
"""
from tkc_dino.descriptor import DinoDescriptor, DinoViTB8, DinoViTB16, DinoViTS8, DinoViTS16
from tkc_dino.specs import SPECS, ViTSpec
from tkc_dino.vit import VisionTransformer

__all__ = ["DinoDescriptor", "DinoViTS8", "DinoViTS16", "DinoViTB8", "DinoViTB16", "SPECS", "ViTSpec", "VisionTransformer"]
