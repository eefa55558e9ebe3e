descriptor:
  name: contact
  bin_size: 6
  stride: 4
  blur_sigma: 1.0
  channels: rgb
  pooling: opencv
correspondence:
  name: argmax
  subpixel: false
  keep_heatmaps: true
  mutual: true
  mutual_px: 12.0
  refine: none
  refine_patch_px: 41
  refine_radius_px: 8
solver:
  name: ransac
  inlier_mm: 0.4
  min_inliers: 2
  weighted: true
  max_rotation_deg: 10.0
sensor:
  name: sim
  background: taxim_mini
  flat_reference: true
  deform: true
  contact_gain: 1.0
  noise_std: 0.9
  pattern_std: 1.2
  offset_std: 1.2
  gain_std: 0.01
  mjpg_quality: 0
  supersample: 2
  calibration_file: null
  threads: 1
  calibration:
    mm_per_px:
    - 0.0634
    - 0.0634
    center_px:
    - 159.5
    - 119.5
    axes:
    - - 1.0
      - 0.0
    - - 0.0
      - -1.0
    image_size:
    - 240
    - 320
  profile: gelsight_mini
robot:
  name: sim
  initial_offset:
    x_mm: 5.0
    z_mm: 5.0
    theta_deg: 3.0
  fixed_offset: null
  regrasp_noise:
    x_mm: 0.05
    z_mm: 0.05
    theta_deg: 0.2
  press_depth_mm:
  - 0.45
  - 0.55
  width_mm: null
  width_std_mm: 0.05
  slip: null
task:
  name: gear
  demo: null
  keypoints_uv:
  - - 79.0
    - 61.0
  - - 240.0
    - 61.0
  object:
    kind: gear
    teeth: 20
    module_mm: 1.5
    center_mm:
    - 0.0
    - -12.0
viz:
  observers: []
loop:
  tau_mm: 0.25
  tau_deg: 1.0
  max_iters: 6
  success_mm: 0.5
  success_deg: null
  fresh_background: true
safety:
  max_step_mm: 8.0
  max_step_deg: 15.0
  max_total_mm: 12.0
  max_total_deg: 25.0
pipeline:
  subtract_background: true
  background_gain: 2.0
  extra_keypoints: 8
  extra_min_separation_px: 24.0
  extra_min_ratio: 0.0
  contact: true
  refine: true
  max_rotation_deg: 10.0
  theta_step_deg: 2.0
  max_shift_mm: 9.0
  candidates: 8
  ambiguity_margin: 0.05
  min_ncc: 0.4
  min_coverage: 0.15
  chance_margin: 0.1
  partial_views: true
  min_partial_coverage: 0.05
  cautious_steps: true
  repeats: true
  precision_mm: 0.08
confidence:
  min_score: 0.0
  max_residual_mm: 1.0
  partial_steps: true
record:
  bag: null
seed: 0
