# GelSight Mini through OpenCV/V4L2 (plugin tkc_gelsight). Found by name; set serial to choose
# among several sensors, or device (/dev/videoN, a /dev/v4l/by-id link, an index) to skip discovery.
name: gelsight_mini
device: null
serial: null
width: 3280          # the Mini's only stream mode: 3280x2464 MJPG
height: 2464
fourcc: MJPG
crop: 0.15           # vendor crop of each border
output_size: [240, 320]
warmup_frames: 15    # first frames after opening are dark
frame_timeout_s: 2.0 # no new frame this long = frozen/unplugged -> reconnect once, then fail
open_timeout_s: 8.0
fresh_frames: 1      # capture() waits for a frame newer than the call
reconnect: true
# Per-setup values: measure them with `tkc calibrate sensor=gelsight_mini robot=franka`.
calibration:
  mm_per_px: [0.0634, 0.0634]   # vendor FAQ value at 240x320
  center_px: [159.5, 119.5]
  axes: [[1.0, 0.0], [0.0, -1.0]]
  image_size: [240, 320]
