# Sub-pixel Euclidean direct alignment of the field (ECC for one channel, Gauss-Newton for C).
defaults:
  - /tkc_defaults/refiner/direct@_here_
  - _self_

name: direct
