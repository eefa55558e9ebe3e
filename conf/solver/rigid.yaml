# Least-squares 2-D rigid fit, K >= 2, never a reflection.
# Options and defaults: `tkc plugins` (from the constructor of tkc_classic.solvers.RigidSolver; its docstring documents each).
defaults:
  - /tkc_defaults/solver/rigid@_here_   # every option with its Python default
  - _self_

name: rigid
