# Franka Research 3 / Panda through franky-control (plugin tkc_franka). Needs `pip install
# franky-control` (FR3); a Panda needs franky built against libfranka 0.9.2 (docs/hardware.md).
# Set robot.ip, the axes (x_axis, z_axis: which end-effector axes the gripper plane's +x/+z are)
# and the bounds (max_step_*, max_total_*, workspace_*_m) for your setup; dry_run=true moves nothing.
# Options and defaults: `tkc plugins` (from the constructor of tkc_franka.robot.FrankaRobot; its docstring documents each).
defaults:
  - /tkc_defaults/robot/franka@_here_   # every option with its Python default
  - _self_

name: franka
