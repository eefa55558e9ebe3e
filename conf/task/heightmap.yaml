# Your own part in the simulator, from a height map:
#   tkc run task=heightmap task.object.path=PART.png task.object.mm_per_px=0.05 [task.object.relief_mm=0.5]
# (.npy in mm, or a grey PNG/TIFF: black = lowest, white = relief_mm above it)
name: heightmap
demo: null
keypoints_uv: [[100.0, 80.0], [220.0, 160.0]]
object:
  kind: heightmap
  path: null
  mm_per_px: 0.05
  relief_mm: 1.0
