# The paper's two-keypoint estimate (K = 2).
# Options and defaults: `tkc plugins` (from the constructor of tkc_classic.solvers.TwoPointSolver; its docstring documents each).
defaults:
  - /tkc_defaults/solver/two_point@_here_   # every option with its Python default
  - _self_

name: two_point
