# The verdict: verification against the goal's chance level, rivals (periods, repeats, eigen-probes
# in x, z and theta), rotational symmetry (theta free), partial views, the Cramer-Rao precision.
# Its thresholds are the pipeline node's (pipeline.min_ncc, ambiguity_margin, precision_mm, ...).
defaults:
  - /tkc_defaults/verifier/rivals@_here_
  - _self_

name: rivals
