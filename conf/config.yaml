# tkc run: the paper's Algorithm 1. Every key can be overridden on the command line.
defaults:
  - descriptor: sift
  - correspondence: argmax
  - solver: ransac
  - sensor: sim
  - robot: sim
  - task: gear
  - viz: none          # observers of the loop's events: viz=rerun (pip install "tkc[viz]")
  - _self_

seed: 0

loop:
  tau_mm: 0.25       # stop when |dP| < tau_mm ...
  tau_deg: 1.0       # ... and |theta| < tau_deg
  max_iters: 6       # most captures per run
  success_mm: 0.5    # simulation only: converged and true error below this = success

safety:
  max_step_mm: 8.0   # largest single commanded shift
  max_step_deg: 15.0
  max_total_mm: 12.0 # largest accumulated shift from the first grasp
  max_total_deg: 25.0

pipeline:                       # one default for every object (defaults: tkc.pipeline.PipelineSettings)
  subtract_background: true     # describe 128 + gain*(image - demo background) when the demo has one
  background_gain: 2.0
  extra_keypoints: 8            # also match up to this many distinctive goal points on the contact
  extra_min_separation_px: 24   # spacing of the proposed points, px
  extra_min_ratio: 0.0          # ... each at least this fraction as distinctive as the least distinctive demo keypoint
  contact: true                 # whole-contact registration + sub-pixel refinement + verification of every estimate
  refine: true                  # ... the sub-pixel ECC refinement (kept only where it improves the score)
  max_rotation_deg: 10          # rotation prior of the contact search (a grasp turns the object at most this)
  theta_step_deg: 2             # ... its angle grid
  max_shift_mm: 9               # ... largest translation considered
  candidates: 8                 # separated optima refined
  ambiguity_margin: 0.05        # a rival within margin x the score's 1-mm drop (shared pixels) -> ambiguous (never converged)
  min_ncc: 0.4                  # verification: least correlation of the aligned contact images
  min_coverage: 0.15            # verification: least fraction of the goal's contact in view
  chance_margin: 0.1            # ... and at least this above the goal's chance level (phase-randomised surrogates)
  partial_views: true           # most of the goal's contact out of view, the view matching: a damped step, never converged
  min_partial_coverage: 0.05    # ... at least this in view
  precision_mm: 0.08            # a direction constrained worse than this (1 sigma) is unconstrained

confidence:
  min_score: 0.0         # pairs scoring below this (or failing the correspondence's checks) are dropped
  max_residual_mm: 1.0   # a keypoint fit with a larger RMS residual is not used
  partial_steps: true    # without the contact stage: too few pairs but >= 1 -> translation-only step

hydra:
  job:
    name: run
    chdir: false
  run:
    dir: runs/${now:%Y-%m-%d}/${now:%H-%M-%S}_${task.name}
  sweep:
    dir: multirun/${now:%Y-%m-%d}/${now:%H-%M-%S}
    subdir: ${hydra.job.num}
  callbacks:
    sweep_table:
      _target_: tkc.sweep.SweepTable
