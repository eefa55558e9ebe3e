# Simulated GelSight Mini (240x320): Taxim optics with the real GelSight Mini calibration (docs/simulator.md).
# sensor.calibration (mm_per_px, center_px, axes, image_size) defaults to tkc.geometry.SensorCalibration:
# the vendor figures for 240x320.
# Options and defaults: `tkc plugins` (from the constructor of tkc_sim.sensor.SimSensor; its docstring documents each).
defaults:
  - /tkc_defaults/sensor/sim@_here_   # every option with its Python default
  - _self_

name: sim
