# Franka Research 3 / Panda through franky-control (plugin tkc_franka). Needs `pip install
# franky-control` (FR3); a Panda needs franky built against libfranka 0.9.2 (docs/hardware.md).
name: franka
ip: 172.16.0.2
relative_dynamics_factor: 0.05   # fraction of the robot's velocity/acceleration/jerk limits
# Which end-effector axes the gripper plane's +x_mm and +z_mm are (sensor on a finger pad, facing
# along EE +x here); rotation_axis null = x_axis cross z_axis.
x_axis: "+y"
z_axis: "+z"
rotation_axis: null
# Bounds, enforced in the adapter as well as in the loop.
max_step_mm: 6.0
max_step_deg: 15.0
max_total_mm: 15.0        # from the pose at connect
max_total_deg: 30.0
workspace_min_m: null     # e.g. [0.25, -0.30, 0.05], TCP box in the base frame
workspace_max_m: null     # e.g. [0.75,  0.30, 0.60]
gripper_speed_mps: 0.05
grasp_force_n: 20.0
epsilon_inner_mm: 5.0     # grasp succeeds if width-inner < measured < width+outer
epsilon_outer_mm: 5.0
release_margin_mm: 10.0   # open to grasp width + margin (null: open fully)
motion_timeout_s: 30.0
gripper_timeout_s: 15.0
dry_run: false            # true: log every command, move nothing
realtime: false           # true: require a realtime kernel
