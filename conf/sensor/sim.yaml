# Simulated GelSight Mini (240x320).
name: sim
calibration:
  mm_per_px: [0.0634, 0.0634]   # vendor figure for 240x320
  center_px: [159.5, 119.5]     # pixel on the gripper's rotation axis
  axes: [[1, 0], [0, -1]]       # image (right, down) mm -> gripper (x, z)
  image_size: [240, 320]
gel_sigma_mm: 0.12
gain: 160.0
noise_std: 1.0
