# tkc run: the paper's Algorithm 1. Every key can be overridden on the command line.
defaults:
  - descriptor: contact   # the registration field (tkc.field); keypoints by dense RootSIFT
  - correspondence: argmax
  - solver: ransac
  - search: grid       # the registration stages over the descriptor's field (docs/estimation.md)
  - refiner: direct
  - verifier: rivals
  - sensor: sim
  - robot: sim
  - task: gear
  - viz: none          # observers of the loop's events: viz=rerun (pip install "tkc[viz]")
  # The nodes loop, safety, pipeline and confidence with every key at its Python default (the
  # dataclasses tkc.settings.LoopConfig, SafetyConfig, tkc.pipeline.PipelineSettings and
  # ConfidenceSettings document each key; `tkc run --cfg job` prints them all). Override below
  # or on the command line: loop.tau_mm=0.1
  - /tkc_defaults/loop@loop
  - /tkc_defaults/safety@safety
  - /tkc_defaults/pipeline@pipeline      # one default for every object (a task may override keys)
  - /tkc_defaults/confidence@confidence
  - /tkc_defaults/record@record          # record.bag=RUN.mcap: the run as a ROS 2 bag (docs/ros.md)
  - _self_

seed: 0

hydra:
  job:
    name: run
    chdir: false
  run:
    dir: runs/${now:%Y-%m-%d}/${now:%H-%M-%S}_${task.name}
  sweep:
    dir: multirun/${now:%Y-%m-%d}/${now:%H-%M-%S}
    subdir: ${hydra.job.num}
  callbacks:
    sweep_table:
      _target_: tkc.sweep.SweepTable
