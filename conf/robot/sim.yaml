# Simulated gripper: start at a random offset (initial_offset: uniform half-ranges), re-grasp
# with a small error (regrasp_noise, press_depth_mm, width_std_mm, slip).
# Options and defaults: `tkc plugins` (from the constructor of tkc_sim.robot.SimRobot; its docstring documents each).
defaults:
  - /tkc_defaults/robot/sim@_here_   # every option with its Python default
  - _self_

name: sim
