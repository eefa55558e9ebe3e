# A plate with embossed letters (strokes 0.6 mm wide, 0.3 mm high), larger than the sensor field.
name: text
demo: null
keypoints_uv: [[62.0, 100.0], [250.0, 100.0]]   # tops of the 'T' and the '4' (u, v) px
object:
  kind: text
  text: "TKC 42"
  char_height_mm: 5.0
  stroke_mm: 0.6
  relief_mm: 0.3
  plate_mm: [40.0, 24.0]
