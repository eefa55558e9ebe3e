# Baseline: normalised raw patches (template matching by NCC with correspondence=argmax).
# Options and defaults: `tkc plugins` (from the constructor of tkc_baselines.ncc.NccDescriptor; its docstring documents each).
defaults:
  - /tkc_defaults/descriptor/ncc@_here_   # every option with its Python default
  - _self_

name: ncc
