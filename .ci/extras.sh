#!/usr/bin/env bash
# Optional test peers: the joblib and Ray Hydra launchers (they resolve together: joblib<1.6, cloudpickle<3).
set -euo pipefail
pip install -q ".[sweeps,ray]"
# ros: rosbags (ROS 2 bags in and out, no ROS installation; the tests write and read real bags)
pip install -q ".[ros]"
# viz: the rerun SDK (viz=rerun tests read the .rrd back) and headless Chromium + Playwright's driver for
# the report.html tests (Playwright drives the system Chromium: no browser download).
pip install -q ".[viz]" playwright
if ! command -v chromium >/dev/null 2>&1; then
  if [ "$(id -u)" = 0 ]; then SUDO=; else SUDO=sudo; fi
  $SUDO apt-get install -y -q chromium >/dev/null 2>&1 || { $SUDO apt-get update -q >/dev/null && $SUDO apt-get install -y -q chromium >/dev/null; }
fi
