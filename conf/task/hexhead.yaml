# object-suite part: hexhead (a flat face with raised lettering: the contact grows with the press)
name: hexhead
demo: null
keypoints_uv: [[100.0, 80.0], [220.0, 160.0]]
object:
  kind: hexhead
