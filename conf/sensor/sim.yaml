# Simulated GelSight Mini (240x320).
name: sim
calibration:
  mm_per_px: [0.0634, 0.0634]   # vendor figure for 240x320
  center_px: [159.5, 119.5]     # pixel on the gripper's rotation axis
  axes: [[1, 0], [0, -1]]       # image (right, down) mm -> gripper (x, z)
  image_size: [240, 320]
# Taxim optics with the real GelSight Mini calibration (docs/simulator.md)
background: taxim_mini     # real no-contact frame; or synthetic, or a path to your sensor's frame
flat_reference: true       # a flat gel renders as the background
deform: true               # gel elastic spread (Taxim's blur pyramid)
contact_gain: 1.0          # scale of the colour change (1 = calibrated)
noise_std: 0.9             # per-frame noise, levels (real: 0.7-1.1)
pattern_std: 1.2           # per-grasp smooth offset pattern, levels
offset_std: 1.2            # per-grasp channel offset, levels
gain_std: 0.01             # per-grasp global gain drift (fraction)
mjpg_quality: 0            # 1..100: JPEG round trip as over the MJPG stream; 0 = off
supersample: 2             # object samples per pixel side (anti-aliased edges)
calibration_file: null     # another Taxim calibration from tools/sim_taxim_data.py
threads: 1                 # torch threads while rendering (0 = torch's setting)
