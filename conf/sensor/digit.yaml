# DIGIT through OpenCV/V4L2 (plugin tkc_gelsight): found by name ("DIGIT") and serial through
# /dev/v4l/by-id, 320x240 at 60 fps, no crop; its geometry is the `digit` profile (docs/sensors.md).
# Options and defaults: `tkc plugins` (tkc_gelsight.sensor.Digit).
defaults:
  - /tkc_defaults/sensor/digit@_here_   # every option with its Python default
  - _self_

name: digit
