"""tkc_ros: ROS 2 data in and out, with no ROS installation (the pure-Python ``rosbags`` library,
``pip install "tkc-tactile[ros]"``): replaying a rosbag2 image topic (:mod:`tkc_ros.bag`, used by
``sensor=replay``) and recording a run as a ROS 2 bag (:mod:`tkc_ros.recorder`, ``record.bag=``).
See docs/ros.md."""
