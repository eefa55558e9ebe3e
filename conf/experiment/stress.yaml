# @package _global_
# A harder, realistic protocol: start offsets +-5 mm and +-8 deg, re-grasp noise 0.1 mm / 0.5 deg,
# press depth 0.3-0.7 mm per grasp, and an occasional slip. One trial per seed:
#   tkc run -m +experiment=stress task=key 'seed=range(40)'
#   python tools/object_suite.py            # every object of the suite, one table each
# Every robot value of the protocol is stated, also where it equals the sim robot's current default
# (tkc_sim.robot.SimRobot): the protocol stays the same if a default changes.
robot:
  initial_offset: {x_mm: 5.0, z_mm: 5.0, theta_deg: 8.0}
  fixed_offset: null
  regrasp_noise: {x_mm: 0.1, z_mm: 0.1, theta_deg: 0.5}
  press_depth_mm: [0.3, 0.7]
  width_std_mm: 0.05
  slip: {probability: 0.1, mean_mm: 0.3, std_mm: 0.1, theta_std_deg: 0.3}
