"""The run folder: everything a run did, written as it happens.

Layout (inside Hydra's output dir)::

    config.yaml          the resolved config
    demo/                the demonstration used (demo.json, goal.png)
    iterations.jsonl     one JSON record per iteration, appended and flushed as it happens
    images/iter_NNN.png  the current image of each iteration
    matches/iter_NNN.png goal and current side by side, correspondences drawn, coloured by score
    heatmaps/iter_NNN.png each keypoint's similarity over the current image (when the correspondence has them)
    summary.json         the result (written last; on a crash it holds the error)

:class:`RunLogObserver` writes the demonstration, the figures and the records from the loop's
events (:mod:`tkc.events`), and ``summary.json`` from the :class:`~tkc.events.Result` the loop
sends at its end (also when the run failed before any other event).
"""
from __future__ import annotations

from pathlib import Path
from typing import Any

from omegaconf import DictConfig, OmegaConf

from tkc import events as ev
from tkc.demo import Demonstration, write_image
from tkc.fsutil import append_whole, atomic_write_text, inside, json_text, make_dirs, open_nofollow
from tkc.types import Image, Matches
from tkc.viz import heatmap_figure, match_figure


def figure_path(kind: str, index: int) -> str:
    """The run-folder path of iteration ``index``'s figure of ``kind`` (``images``, ``matches``,
    ``heatmaps``), as the records name it: ``images/iter_003.png``."""
    return f"{kind}/iter_{index:03d}.png"


class RunLog:
    """Writes the run folder ``root``."""

    def __init__(self, root: str | Path) -> None:
        self.root = Path(root)
        self.root.mkdir(parents=True, exist_ok=True)
        self._iters = self.root / "iterations.jsonl"

    def write_config(self, cfg: DictConfig) -> None:
        atomic_write_text(self.root / "config.yaml", OmegaConf.to_yaml(cfg, resolve=True))

    def write_demo(self, demo: Demonstration) -> Path:
        return demo.save(make_dirs(self.root, "demo"))  # never through a symlinked demo/

    def path(self, rel: str) -> Path:
        """The run-folder path ``rel`` to write, its folder created; a symbolic link on the way is
        refused (one sentence), never written through."""
        make_dirs(self.root, Path(rel).parent)
        return inside(self.root, rel)

    def write_image(self, kind: str, index: int, image: Image) -> str:
        rel = figure_path(kind, index)
        write_image(self.path(rel), image)
        return rel

    def write_matches(self, index: int, goal: Image, current: Image, matches: Matches) -> str:
        rel = figure_path("matches", index)
        write_image(self.path(rel), match_figure(goal, current, matches))
        hm = heatmap_figure(current, matches)  # None when the correspondence gives no heatmaps
        if hm is not None:
            write_image(self.path(figure_path("heatmaps", index)), hm)
        return rel

    def append(self, record: dict[str, Any]) -> None:
        with open_nofollow(self._iters, append=True, binary=True) as f:
            append_whole(f, (json_text(record) + "\n").encode())  # whole or not at all (a full disk)

    def write_summary(self, summary: dict[str, Any]) -> None:
        # a unique temporary name (O_EXCL: a planted link is never followed), then os.replace
        atomic_write_text(self.root / "summary.json", json_text(summary, indent=2))


class RunLogObserver(ev.Observer):
    """The run folder from the loop's events: ``demo/`` (:class:`~tkc.events.Demonstration`),
    the current image and the match figure of each iteration (:class:`~tkc.events.Estimated`),
    its record in ``iterations.jsonl`` (:class:`~tkc.events.Iteration`) and ``summary.json``
    (:class:`~tkc.events.Result`)."""

    name = "runlog"

    def __init__(self, log: RunLog) -> None:
        self.log = log

    def on_demonstration(self, e: ev.Demonstration) -> None:
        self.log.write_demo(e.demo)

    def on_estimated(self, e: ev.Estimated) -> None:
        self.log.write_image("images", e.iteration, e.image)
        self.log.write_matches(e.iteration, e.goal, e.image, e.estimate.matches)

    def on_iteration(self, e: ev.Iteration) -> None:
        self.log.append(e.record.to_json())

    def on_result(self, e: ev.Result) -> None:
        self.log.write_summary(e.summary.to_json())
