"""Realism check of the simulated GelSight Mini: same as ``tkc sim-check`` (see tkc_sim/check.py)."""
from tkc_sim.check import main

if __name__ == "__main__":
    raise SystemExit(main())
