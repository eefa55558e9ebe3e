# GelSight Mini through OpenCV/V4L2 (plugin tkc_gelsight). Found by name; set serial to choose
# among several sensors, or device (/dev/videoN, a /dev/v4l/by-id link, an index) to skip discovery.
# sensor.calibration (mm_per_px, center_px, axes, image_size) defaults to tkc.geometry.SensorCalibration:
# the vendor figures for 240x320.
# Measure your setup's with `tkc calibrate sensor=gelsight_mini robot=franka`.
# Options and defaults: `tkc plugins` (from the constructor of tkc_gelsight.sensor.GelSightMini; its docstring documents each).
defaults:
  - /tkc_defaults/sensor/gelsight_mini@_here_   # every option with its Python default
  - _self_

name: gelsight_mini
