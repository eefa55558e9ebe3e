# Baseline: Euclidean image registration (phase correlation, then ECC over a pyramid); keypoints
# are mapped through the warp. Ignores descriptors (pair it with the cheap descriptor=ncc).
# Options and defaults: `tkc plugins` (from the constructor of tkc_baselines.ecc.EccRegistration; its docstring documents each).
defaults:
  - /tkc_defaults/correspondence/ecc@_here_   # every option with its Python default
  - _self_

name: ecc
