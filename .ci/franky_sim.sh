#!/usr/bin/env bash
# Installs the two protocol-level Franka simulators used by tests/plugins/tkc_franka/, each in
# its own venv, used only as the simulator process (nothing goes into the test venv):
#   franky-sim 1.0.4  (MuJoCo; happy paths)         -> $CACHE/franky-sim-venv
#   franka-sim 1.1.7  (real reflexes; error paths;  -> $CACHE/franka-sim-venv
#                      pins numpy 1.26, runs offline on franky-sim's FR3 model)
# CACHE = $TKC_CI_CACHE, else <repo>/.ci-cache (or /tmp/tkc-ci-cache when the repo is read-only).
# franky-control itself (the client) belongs in the test venv: pip install ".[test,franka]".
# Re-running is a no-op once installed. Prints the franky-sim executable.
set -euo pipefail
repo="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cache="${TKC_CI_CACHE:-$repo/.ci-cache}"
if ! mkdir -p "$cache" 2>/dev/null || ! [ -w "$cache" ]; then
  cache=/tmp/tkc-ci-cache
  mkdir -p "$cache"
fi
python="${PYTHON:-python3}"

install() {  # install VENV MODULE REQUIREMENT
  local venv="$cache/$1"
  if [ -x "$venv/bin/python" ] && "$venv/bin/python" -c "import $2" 2>/dev/null; then
    return 0
  fi
  "$python" -m venv "$venv"
  "$venv/bin/pip" install -q --disable-pip-version-check "$3"
  "$venv/bin/python" -c "import $2"
}

install franky-sim-venv franky_sim "franky-sim==1.0.4"
install franka-sim-venv franka_sim "franka-sim==1.1.7"
"$cache/franky-sim-venv/bin/franky-sim" --help >/dev/null
echo "$cache/franky-sim-venv/bin/franky-sim"
