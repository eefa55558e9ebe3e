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
  - /tkc_defaults/eval@eval   # every key at its default: the dataclass tkc.settings.EvalConfig documents each
  - _self_

# A dataset folder (see docs/evaluation.md); by default one per task, made with
#   tkc dataset datasets/gear --task gear --trials 200
dataset: datasets/${task.name}

hydra:
  job:
    name: eval
  run:
    dir: evals/${now:%Y-%m-%d}/${now:%H-%M-%S}_${task.name}
  sweep:
    dir: multirun/${now:%Y-%m-%d}/${now:%H-%M-%S}_eval
