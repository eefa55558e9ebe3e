# The reconstructed gel surface's slopes (tkc.shape) as the registration field (keypoints described by dense RootSIFT).
# descriptor.calibration=gel.json: a `tkc shape calibrate` file (unset: the simulator calibrates its own gel).
# Options and defaults: `tkc plugins` (from the constructor of tkc_classic.shape.ShapeDescriptor).
defaults:
  - /tkc_defaults/descriptor/shape@_here_   # every option with its Python default
  - _self_

name: shape
