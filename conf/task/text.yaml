# A plate with embossed letters (strokes 0.6 mm wide, 0.3 mm high), larger than the sensor field.
name: text
demo: null
keypoints_uv: [[74.0, 101.0], [236.0, 158.0]]   # top-left of the K, foot of the 4 (u, v) px
object:
  kind: text
  text: "TKC 42"
  char_height_mm: 5.0
  stroke_mm: 0.6
  relief_mm: 0.3
  plate_mm: [40.0, 24.0]
