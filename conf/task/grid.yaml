# object-suite part: grid
name: grid
demo: null
keypoints_uv: [[100.0, 80.0], [220.0, 160.0]]
object:
  kind: pads
  grid: true
