# @package _global_
# The paper's protocol (Sec. V-A) in the simulator: each trial starts from an offset uniform in
# +-5 mm in x and z (theta 0; set robot.initial_offset.theta_deg for rotations), one trial per seed:
#   tkc run -m +experiment=paper_protocol task=block                  # 20 trials, seeds 0..19
#   tkc run -m +experiment=paper_protocol task=gear 'seed=range(100,150)'   # 50 trials, seeds 100..149
#   tkc run +experiment=paper_protocol task=block seed=3              # one trial
# The same offsets for an offline dataset: tkc dataset datasets/block --task block --trials 200 --range-mm 5
# Every robot value of the protocol is stated, also where it equals the sim robot's current default
# (tkc_sim.robot.SimRobot): the protocol stays the same if a default changes.
robot:
  initial_offset: {x_mm: 5.0, z_mm: 5.0, theta_deg: 0.0}   # uniform half-ranges
  fixed_offset: null
  regrasp_noise: {x_mm: 0.05, z_mm: 0.05, theta_deg: 0.2}   # Gaussian std per re-grasp
  press_depth_mm: [0.45, 0.55]                              # uniform per grasp
  width_std_mm: 0.05
  slip: null

hydra:
  sweeper:
    params:
      seed: range(0,20)   # N trials = the number of seeds
