# The paper's f^C: cosine similarity to every current cell, argmax.
name: argmax
subpixel: false
keep_heatmaps: true
mutual: true       # cycle check: reject matches whose back-match misses the goal keypoint
mutual_px: 12.0
refine: none       # "ncc": sub-pixel refinement by local normalised cross-correlation
refine_patch_px: 41
refine_radius_px: 8
