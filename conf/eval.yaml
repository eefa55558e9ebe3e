# tkc eval: offline accuracy of a pipeline on a dataset (the paper's eq. (1) and more).
# Everything of conf/config.yaml (groups, pipeline, confidence) applies, so eval measures exactly
# the pipeline `tkc run` uses.
#   tkc eval dataset=PATH                        one configuration
#   tkc eval -m descriptor=sift,ncc solver=two_point,rigid task=gear,block
#                                                a sweep -> <sweep dir>/table.md, table.csv, errors.png
# Parallel sweeps (pip install 'tkc[sweeps]'): add hydra/launcher=joblib hydra.launcher.n_jobs=2.
# Ray ('tkc[ray]'): hydra/launcher=ray (+hydra.launcher.ray.init.address=... for a cluster).
# SLURM ('tkc[slurm]'): hydra/launcher=submitit_slurm hydra.launcher.partition=...
defaults:
  - config
  - _self_

# A dataset folder (see docs/evaluation.md); by default one per task, made with
#   tkc dataset datasets/gear --task gear --trials 200
dataset: datasets/${task.name}

eval:
  gross_mm: 2.0        # an error above this (mm) is a gross failure
  figures: 4           # trials drawn as match + heatmap pictures into <job>/figures/
  cache_dir: .tkc-cache  # matches cache shared by jobs (null = off); keyed by dataset+descriptor+correspondence
  batch_size: 8        # images per descriptor call
  progress: auto       # tqdm bar: auto (only on a terminal) | true | false
  keypoints_uv: null   # override the demonstration's keypoints [[u, v], ...]

hydra:
  job:
    name: eval
  run:
    dir: evals/${now:%Y-%m-%d}/${now:%H-%M-%S}_${task.name}
  sweep:
    dir: multirun/${now:%Y-%m-%d}/${now:%H-%M-%S}_eval
