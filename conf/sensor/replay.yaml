# Replays a folder of images (name order) or a video file as the sensor: sensor.source=PATH.
name: replay
source: ???
loop: true
crop: null           # null: the vendor 0.15 for raw camera frames, none for frames already 240x320
output_size: [240, 320]
calibration:
  mm_per_px: [0.0634, 0.0634]
  center_px: [159.5, 119.5]
  axes: [[1.0, 0.0], [0.0, -1.0]]
  image_size: [240, 320]
