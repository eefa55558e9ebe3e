# Dense RootSIFT (kornia): offline, no weights.
name: sift
bin_size: 6       # px per spatial bin; a descriptor covers 4x4 bins
stride: 4         # grid spacing, px
blur_sigma: 1.0   # Gaussian pre-blur, px
channels: rgb     # gray (128-d) | rgb (a descriptor per colour channel, 384-d)
