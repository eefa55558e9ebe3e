# Stream the run (or `tkc eval`'s trials) to the rerun viewer: pip install "tkc[viz]".
#   tkc run task=gear viz=rerun                         a viewer is spawned when there is a display,
#                                                       else the recording goes to <run folder>/recording.rrd
#   tkc run task=gear viz=rerun viz.save=gear.rrd       write a recording (open it later: rerun gear.rrd)
#   tkc run task=gear viz=rerun viz.connect=HOST:9876   stream to a viewer started with: rerun --port 9876
# More observers at once: viz.observers=[rerun,NAME] (entry-point group tkc.observer).
# Options and defaults (save, connect, spawn, heatmaps, surface_scale, application_id): the constructor of
# tkc_rerun.observer.RerunObserver (its docstring documents each; docs/visualization.md).
defaults:
  - /tkc_defaults/viz/rerun@_here_   # every option with its Python default
  - _self_

observers: [rerun]
