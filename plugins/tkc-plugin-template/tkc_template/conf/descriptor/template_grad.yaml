name: template_grad
cell_px: 8     # pooling cell size, px
bins: 8        # orientation bins
stride: 4      # grid spacing, px
