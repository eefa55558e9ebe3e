# The paper's f^C: cosine similarity to every current cell, argmax.
name: argmax
subpixel: false
keep_heatmaps: true
