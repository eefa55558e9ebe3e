"""The run folder: everything a run did, written as it happens.

Layout (inside Hydra's output dir)::

    config.yaml          the resolved config
    demo/                the demonstration used (demo.json, goal.png)
    iterations.jsonl     one JSON record per iteration, appended and flushed as it happens
    images/iter_NNN.png  the current image of each iteration
    matches/iter_NNN.png goal and current side by side, correspondences drawn, coloured by score
    heatmaps/iter_NNN.png each keypoint's similarity over the current image (when the correspondence has them)
    summary.json         the result (written last; on a crash it holds the error)
"""
from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

from omegaconf import DictConfig, OmegaConf

from tkc.demo import Demonstration, write_image
from tkc.types import Image, Matches


class RunLog:
    """Writes the run folder ``root``."""

    def __init__(self, root: str | Path) -> None:
        self.root = Path(root)
        self.root.mkdir(parents=True, exist_ok=True)
        self._iters = self.root / "iterations.jsonl"

    def write_config(self, cfg: DictConfig) -> None:
        (self.root / "config.yaml").write_text(OmegaConf.to_yaml(cfg, resolve=True))

    def write_demo(self, demo: Demonstration) -> Path:
        return demo.save(self.root / "demo")

    def write_image(self, kind: str, index: int, image: Image) -> str:
        rel = f"{kind}/iter_{index:03d}.png"
        write_image(self.root / rel, image)
        return rel

    def write_matches(self, index: int, goal: Image, current: Image, matches: Matches) -> str:
        from tkc.viz import heatmap_figure, match_figure

        rel = f"matches/iter_{index:03d}.png"
        write_image(self.root / rel, match_figure(goal, current, matches))
        hm = heatmap_figure(current, matches)  # None when the correspondence gives no heatmaps
        if hm is not None:
            write_image(self.root / f"heatmaps/iter_{index:03d}.png", hm)
        return rel

    def append(self, record: dict[str, Any]) -> None:
        with self._iters.open("a") as f:
            f.write(json.dumps(record) + "\n")
            f.flush()
            os.fsync(f.fileno())

    def write_summary(self, summary: dict[str, Any]) -> None:
        tmp = self.root / "summary.json.tmp"
        tmp.write_text(json.dumps(summary, indent=2))
        tmp.replace(self.root / "summary.json")
