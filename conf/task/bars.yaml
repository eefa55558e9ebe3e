# object-suite part: bars (straight bars 6 deg off the z axis: free along them)
name: bars
demo: null
keypoints_uv: [[100.0, 80.0], [220.0, 160.0]]
object:
  kind: bars
