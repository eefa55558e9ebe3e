# object-suite part: washer (rotationally symmetric: converges in x, z with theta free)
name: washer
demo: null
keypoints_uv: [[100.0, 80.0], [220.0, 160.0]]
object:
  kind: washer
