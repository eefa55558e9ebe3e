# No viewer (the default). The run folder and the console line are written anyway.
observers: []
