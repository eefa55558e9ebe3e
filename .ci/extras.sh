#!/usr/bin/env bash
# Optional test peers: the joblib and Ray Hydra launchers (they resolve together: joblib<1.6, cloudpickle<3).
set -euo pipefail
pip install -q ".[sweeps,ray]"
