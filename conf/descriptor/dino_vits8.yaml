# DINO ViT-S/8 (the paper's descriptor) dense descriptors (Amir et al.), see docs/dino.md: a preset of the one `dino`
# plugin (its default model). Needs the official weights (torch hub cache or descriptor.weights=PATH);
# for offline work use descriptor=sift.
# Options and defaults: `tkc plugins` (from the constructor of tkc_dino.descriptor.DinoDescriptor; its docstring documents each).
defaults:
  - /tkc_defaults/descriptor/dino@_here_   # every option with its Python default
  - _self_

name: dino
