# object-suite part: pads
name: pads
demo: null
keypoints_uv: [[100.0, 80.0], [220.0, 160.0]]
object:
  kind: pads
