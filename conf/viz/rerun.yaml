# Stream the run (or `tkc eval`'s trials) to the rerun viewer: pip install "tkc[viz]".
#   tkc run task=gear viz=rerun                         a viewer is spawned when there is a display,
#                                                       else the recording goes to <run folder>/recording.rrd
#   tkc run task=gear viz=rerun viz.save=gear.rrd       write a recording (open it later: rerun gear.rrd)
#   tkc run task=gear viz=rerun viz.connect=HOST:9876   stream to a viewer started with: rerun --port 9876
# More observers at once: viz.observers=[rerun,NAME] (entry-point group tkc.observer).
observers: [rerun]
save: null            # PATH.rrd
connect: null         # HOST:PORT of a running viewer
spawn: auto           # auto: only with a display and neither save nor connect | true | false
heatmaps: true        # log each keypoint's heatmap (when the correspondence gives them)
application_id: tkc
