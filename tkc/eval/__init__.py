"""Offline evaluation: datasets, the paper's eq. (1) and friends, cached predictions, tables."""
