#!/usr/bin/env bash
# Installs franky-sim (a simulator speaking the libfranka network protocol) into its own venv,
# used only as the simulator process by tests/plugins/tkc_franka/test_franky_sim.py.
# Nothing else: franky-control itself belongs in the test venv (pip install -e .[franka]).
# Venv: $TKC_FRANKY_SIM_VENV, else <repo>/.ci-cache/franky-sim-venv (or /tmp/tkc-franky-sim-venv
# when the repo is read-only). Re-running is a no-op once installed. Prints the executable.
set -euo pipefail
repo="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
venv="${TKC_FRANKY_SIM_VENV:-$repo/.ci-cache/franky-sim-venv}"
if ! mkdir -p "$(dirname "$venv")" 2>/dev/null || ! [ -w "$(dirname "$venv")" ]; then
  venv=/tmp/tkc-franky-sim-venv
fi
exe="$venv/bin/franky-sim"
if [ -x "$exe" ] && "$venv/bin/python" -c "import franky_sim" 2>/dev/null; then
  echo "$exe"; exit 0
fi
python="${PYTHON:-python3}"
"$python" -m venv "$venv"
"$venv/bin/pip" install -q --disable-pip-version-check "franky-sim==1.0.4"
"$exe" --help >/dev/null
echo "$exe"
