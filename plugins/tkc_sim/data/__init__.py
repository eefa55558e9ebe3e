"""Calibration data of the simulated GelSight Mini (derived from Taxim, MIT; see README.md)."""
