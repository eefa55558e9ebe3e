# The paper's f^C: cosine similarity to every current cell, argmax (+ the mutual cycle check).
# Options and defaults: `tkc plugins` (from the constructor of tkc_classic.argmax.ArgmaxCorrespondence; its docstring documents each).
defaults:
  - /tkc_defaults/correspondence/argmax@_here_   # every option with its Python default
  - _self_

name: argmax
