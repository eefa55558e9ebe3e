"""tkc_ros: a run recorded as a ROS 2 bag (``record.bag=RUN.mcap``, :mod:`tkc_ros.recorder`), with no
ROS installation (the pure-Python ``rosbags`` library: ``pip install "tkc-tactile[ros]"``). Bags in
are the replay sensor's (``sensor=replay sensor.path=BAG``, :mod:`tkc_gelsight.bag`). See docs/ros.md."""
