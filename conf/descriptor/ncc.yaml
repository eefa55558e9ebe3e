# Baseline: normalised raw patches (template matching by NCC with correspondence=argmax).
name: ncc
patch: 15         # patch side, px (odd)
stride: 4         # grid spacing, px
blur_sigma: 1.0   # Gaussian pre-blur, px
color: false      # RGB patches instead of gray
