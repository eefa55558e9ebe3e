# DINO ViT-S/8 dense descriptors (Amir et al.), see docs/dino.md. Needs the official weights
# (torch hub cache or descriptor.weights=PATH); for offline work use descriptor=sift.
# Options and defaults: `tkc plugins` (from the constructor of tkc_dino.descriptor.DinoViTS8; its docstring documents each).
defaults:
  - /tkc_defaults/descriptor/dino_vits8@_here_   # every option with its Python default
  - _self_

name: dino_vits8
