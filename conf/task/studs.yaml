# object-suite part: studs (a brick's top: a lattice of round studs, 8 mm pitch; ambiguous one period away)
name: studs
demo: null
keypoints_uv: [[100.0, 80.0], [220.0, 160.0]]
object:
  kind: studs
