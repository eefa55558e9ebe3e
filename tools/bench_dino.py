#!/usr/bin/env python
"""Benchmark of tkc's DINO descriptor vs a reference-style baseline; same as `tkc bench`.

    python tools/bench_dino.py [--size 240x320] [--repeats 5] [--no-baseline] [--device cuda]
"""
import sys

from tkc_dino.bench import main

if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
