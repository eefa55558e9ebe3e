# @package _global_
# The paper's configuration (Sec. IV): two demonstrated keypoints, the two-point estimate, raw
# grey SIFT (with descriptor=dino_* drop the descriptor node below), no checks, no whole-contact stage. Every improvement of tkc is switched off here for comparison:
#   tkc run +experiment=paper task=gear
#   tkc run -m +experiment=paper task=gear,block 'seed=range(40)'
defaults:
  - override /descriptor: sift
  - override /solver: two_point

descriptor:
  channels: gray              # grey images (tkc: rgb)
correspondence:
  mutual: false               # no cycle check
confidence:
  partial_steps: false        # refuse instead of a translation-only step
  max_residual_mm: 1000       # no residual check
pipeline:
  subtract_background: false  # raw images
  contact: false              # no whole-contact registration / verification
  extra_keypoints: 0          # the demonstration's keypoints only
loop:
  fresh_background: false    # no open-finger frame before each grasp (the paper uses no background)
