# Rotation-aware FFT search of the whole field over the pipeline's prior (pipeline.max_rotation_deg,
# theta_step_deg, max_shift_mm, candidates). Options: `tkc plugins` (tkc_classic.search.GridSearch).
defaults:
  - /tkc_defaults/search/grid@_here_   # every option with its Python default
  - _self_

name: grid
