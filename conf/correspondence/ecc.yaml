# Baseline: Euclidean image registration (phase correlation, then ECC over a pyramid); keypoints
# are mapped through the warp. Ignores descriptors (pair it with the cheap descriptor=ncc).
name: ecc
init: phase       # phase | identity
levels: 3         # pyramid levels
iterations: 100   # ECC iterations per level
eps: 1.0e-5
blur_sigma: 1.5   # px
highpass_sigma: 4.0  # px; removes the gel's static illumination (0 = off)
