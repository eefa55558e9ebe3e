# DINO ViT-B/16 dense descriptors (Amir et al.), see docs/dino.md. Needs the official weights
# (torch hub cache or descriptor.weights=PATH); for offline work use descriptor=sift.
name: dino_vitb16
weights: null      # checkpoint path; null = $TORCH_HOME/hub/checkpoints/<official file>, else download
stride: 4          # patch-embedding stride, px (the paper: 4)
load_size: 224     # short side resized to this before the ViT (240x320 -> 224x298); null = as is
layer: 9           # 0-based block
facet: key         # key | query | value | token
bin: true          # log-binning, 17 bins (the reference's correspondence setting)
device: cpu        # cpu | cuda | auto
dtype: fp32        # fp32 | bf16 | fp16 (cuda only); descriptors are returned in float32
batch_size: 4      # images per forward pass
attention_subsample: 1  # 1 = exact; 2 = attend to every other patch per axis (~4x less attention, approximate)
url: null          # mirror of the official file (default: dl.fbaipublicfiles.com)
