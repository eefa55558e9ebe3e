# Replays a folder of images (name order) or a video file as the sensor: sensor.source=PATH (required).
# sensor.calibration (mm_per_px, center_px, axes, image_size) defaults to tkc.geometry.SensorCalibration:
# the vendor figures for 240x320.
# Options and defaults: `tkc plugins` (from the constructor of tkc_gelsight.replay.ReplaySensor; its docstring documents each).
defaults:
  - /tkc_defaults/sensor/replay@_here_   # every option with its Python default
  - _self_

name: replay
