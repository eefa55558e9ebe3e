"""tkc_dino: DINO ViT dense descriptors (Amir et al.) with tkc's own ViT and official weights.

Plugin (group ``tkc.descriptor``): ``dino``, its ``model`` option the backbone (``vits8``, the
paper's, ``vits16``, ``vitb8``, ``vitb16``); the config options ``descriptor=dino_vits8`` ...
``dino_vitb16`` are presets of it. See docs/dino.md.
"""
from tkc_dino.descriptor import DinoDescriptor
from tkc_dino.specs import SPECS, ViTSpec
from tkc_dino.vit import VisionTransformer

__all__ = ["DinoDescriptor", "SPECS", "ViTSpec", "VisionTransformer"]
