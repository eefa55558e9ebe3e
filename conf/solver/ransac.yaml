# Robust rigid fit over K >= 2 pairs (2-point hypotheses, inliers, refit).
# Options and defaults: `tkc plugins` (from the constructor of tkc_classic.solvers.RansacSolver; its docstring documents each).
defaults:
  - /tkc_defaults/solver/ransac@_here_   # every option with its Python default
  - _self_

name: ransac
