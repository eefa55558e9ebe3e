"""Sweep aggregation: after a multirun, one table with a row per job.

Each job writes ``summary.json`` holding ``choices`` (hydra.runtime.choices), ``overrides`` and
its metrics; :class:`SweepTable` (a Hydra callback) collects them into ``results.csv`` in the
sweep folder, for every launcher.
"""
from __future__ import annotations

import csv
import json
from pathlib import Path
from typing import Any

from hydra.experimental.callback import Callback
from omegaconf import DictConfig

CHOICE_GROUPS = ("descriptor", "correspondence", "solver", "sensor", "robot", "task")
METRICS = ("status", "success", "converged", "iterations", "initial_error_mm", "final_error_mm",
           "final_error_deg", "wall_s", "error")


def collect(sweep_dir: str | Path) -> list[dict[str, Any]]:
    """One flat row per ``summary.json`` below ``sweep_dir`` (job folders), sorted by job number."""
    rows = []
    for p in sorted(Path(sweep_dir).glob("*/summary.json")):
        s = json.loads(p.read_text())
        row: dict[str, Any] = {"job": p.parent.name}
        choices = s.get("choices", {})
        for g in CHOICE_GROUPS:
            row[g] = choices.get(g, "")
        row["overrides"] = " ".join(s.get("overrides", []))
        for m in METRICS:
            row[m] = s.get(m, "")
        rows.append(row)
    return sorted(rows, key=lambda r: (len(r["job"]), r["job"]))


def write_csv(rows: list[dict[str, Any]], path: str | Path) -> Path:
    path = Path(path)
    cols: list[str] = []
    for r in rows:
        cols += [c for c in r if c not in cols]
    with path.open("w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=cols)
        w.writeheader()
        w.writerows(rows)
    return path


class SweepTable(Callback):
    """Writes ``<sweep dir>/results.csv`` at the end of a multirun."""

    def on_multirun_end(self, config: DictConfig, **kwargs: Any) -> None:
        sweep_dir = Path(config.hydra.sweep.dir)
        rows = collect(sweep_dir)
        if rows:
            out = write_csv(rows, sweep_dir / "results.csv")
            print(f"sweep table: {out} ({len(rows)} rows)")
