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

pipeline:                       # a task may override these in its own `pipeline:` node
  extra_keypoints: 0            # also match this many auto-proposed distinctive goal keypoints
  extra_min_separation_px: 24   # spacing of the proposed keypoints, px
  extra_min_ratio: 0.8          # ... each at least this fraction as distinctive as the least distinctive demo keypoint
  subtract_background: true     # describe 128 + gain*(image - demo background) when the demo has one
  background_gain: 2.0
  coarse_registration: true     # keypoints give no confident estimate: translation-only step from aligning the contact images
  coarse_min_ncc: 0.5           # ... only if they correlate at least this well (else refuse)
  coarse_gain: 1.0              # ... commanding this fraction of the registered shift
  coarse_max_shift_px: 120      # ... searched up to this shift, px
  coarse_min_shift_mm: 1.0      # ... and only if it is at least this large (smaller cannot bring keypoints back)

confidence:
  min_score: 0.0         # pairs scoring below this (or failing the correspondence's checks) are not used
  max_residual_mm: 1.0   # refuse a step whose fit RMS residual exceeds this
  partial_steps: true    # too few usable pairs but >= 1: take a translation-only step instead of refusing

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
