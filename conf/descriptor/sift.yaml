# Dense RootSIFT (kornia): offline, no weights.
# Options and defaults: `tkc plugins` (from the constructor of tkc_classic.sift.DenseSift; its docstring documents each).
defaults:
  - /tkc_defaults/descriptor/sift@_here_   # every option with its Python default
  - _self_

name: sift
