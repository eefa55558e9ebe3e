# A flat key grasped by its blade: fine features (bitting cuts 0.3-1.2 mm deep, a 0.3 mm groove).
name: key
demo: null                  # a demonstration folder; null = record one in the simulator
keypoints_uv: [[33.3, 91.1], [269.9, 84.8]]   # the valleys of the 2nd and 7th cuts (u, v) px
object:                     # simulator geometry (mm, object frame = demonstrated gripper frame)
  kind: key
  top_mm: 3.0
  first_cut_mm: -11.0
  cut_pitch_mm: 3.0
  cut_depths_mm: [0.6, 1.2, 0.3, 0.9, 1.1, 0.4, 0.8, 0.5]
