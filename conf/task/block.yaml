# Rectangular block grasped near its top edge (the paper's block-alignment task).
name: block
demo: null
keypoints_uv: [[19.0, 66.0], [300.0, 66.0]]   # the two top corners (u, v) px
object:
  kind: block
  width_mm: 18.0
  height_mm: 30.0
  top_mm: 3.5
