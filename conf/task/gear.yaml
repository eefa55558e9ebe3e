# Spur gear grasped by its upper part (the paper's gear-insertion task).
name: gear
demo: null                  # a demonstration folder; null = record one in the simulator
keypoints_uv: [[79.0, 61.0], [240.0, 61.0]]   # two tooth tips in the goal image (u, v) px
object:                     # simulator geometry (mm, object frame = demonstrated gripper frame)
  kind: gear
  teeth: 20
  module_mm: 1.5
  center_mm: [0.0, -12.0]
