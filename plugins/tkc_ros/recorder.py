"""``record.bag=PATH``: the run (or ``tkc eval``'s trials) as a ROS 2 bag, written with rosbags.

Topics (frame ids in brackets; poses in the gripper frame of docs/conventions.md, metres)::

    /tkc/goal/image    sensor_msgs/msg/Image rgb8 [tkc_sensor]        the demonstration's goal, once
    /tkc/image         sensor_msgs/msg/Image rgb8 [tkc_sensor]        each current image (eval: each trial's)
    /tkc/estimate      geometry_msgs/msg/PoseStamped [tkc_gripper]    dP of each estimate
    /tkc/true_offset   geometry_msgs/msg/PoseStamped [tkc_gripper]    the true dP (simulator, eval's dataset)
    /tkc/command       geometry_msgs/msg/PoseStamped [tkc_gripper]    each commanded relative motion
    /tkc/status        std_msgs/msg/String (JSON)                     each iteration's decision, refusals, the result

A path ending in ``.mcap`` is one MCAP file (written as a rosbag2 folder ``PATH.partial`` and
moved into place when the run ends; after a crash that folder is kept and ``mcap recover`` repairs
it); any other path is a rosbag2 folder (``metadata.yaml`` + ``NAME.mcap``: ``ros2 bag play PATH``).
Timestamps are the wall clock (ns) when tkc handled the event, strictly increasing.
"""
from __future__ import annotations

import json
import math
import shutil
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

from tkc.errors import ConfigError
from tkc.events import Observer

from tkc_ros import messages as m

TOPICS = {
    "/tkc/goal/image": m.IMAGE,
    "/tkc/image": m.IMAGE,
    "/tkc/estimate": "geometry_msgs/msg/PoseStamped",
    "/tkc/true_offset": "geometry_msgs/msg/PoseStamped",
    "/tkc/command": "geometry_msgs/msg/PoseStamped",
    "/tkc/status": "std_msgs/msg/String",
}


def _finite(x: Any) -> Any:
    """JSON-safe: NaN/inf as null, numpy scalars as Python numbers."""
    if isinstance(x, dict):
        return {str(k): _finite(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_finite(v) for v in x]
    if isinstance(x, np.generic):
        x = x.item()
    if isinstance(x, float) and not math.isfinite(x):
        return None
    return x


class BagRecorder(Observer):
    """Writes the events of a run to a ROS 2 bag.

    Args:
        bag: the output path: ``RUN.mcap`` (one MCAP file) or a folder name (a rosbag2 bag); must
            not exist.
    """

    name = "rosbag"

    def __init__(self, bag: str, context: Any = None) -> None:
        m.require_rosbags()
        from rosbags.rosbag2 import StoragePlugin, Writer

        self.path = Path(str(bag)).expanduser()
        self.single = self.path.suffix.lower() == ".mcap"
        self.folder = self.path.with_name(self.path.name + ".partial") if self.single else self.path
        for p in {self.path, self.folder}:
            if p.exists():
                raise ConfigError(f"record.bag {str(p)!r} already exists; give a new path (a bag is never overwritten)")
        try:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            self.writer = Writer(self.folder, version=8, storage_plugin=StoragePlugin.MCAP)
            self.writer.open()
        except Exception as e:
            raise ConfigError(f"record.bag {str(self.path)!r} cannot be written ({e}); give a writable path") from None
        ts = m.typestore()
        self._ts = ts
        self._conns = {t: self.writer.add_connection(t, typ, typestore=ts) for t, typ in TOPICS.items()}
        self._last_ns = 0
        self.counts = {t: 0 for t in TOPICS}
        self._closed = False
        print(f"record: ROS 2 bag -> {self.path}", file=sys.stderr)

    # ---- writing ----
    def _now(self) -> int:
        self._last_ns = max(time.time_ns(), self._last_ns + 1)
        return self._last_ns

    def _write(self, topic: str, msg: Any, ns: int) -> None:
        self.writer.write(self._conns[topic], ns, self._ts.serialize_cdr(msg, TOPICS[topic]))
        self.counts[topic] += 1

    def _status(self, payload: dict[str, Any]) -> None:
        self._write("/tkc/status", m.string_msg(json.dumps(_finite(payload), sort_keys=True, default=str)), self._now())

    # ---- events ----
    def on_demonstration(self, e: Any) -> None:
        demo = e.demo
        self._write("/tkc/goal/image", m.image_msg(np.asarray(demo.image), self._now()), self._last_ns)
        self._status({"event": "demonstration", "task": getattr(demo, "task", ""),
                      "keypoints_uv": np.asarray(demo.keypoints_uv, float).tolist(),
                      "gripper_width_mm": float(getattr(demo, "gripper_width_mm", 0.0) or 0.0),
                      "calibration": demo.calibration.as_dict() if getattr(demo, "calibration", None) else None})

    def on_capture(self, e: Any) -> None:
        self._write("/tkc/image", m.image_msg(np.asarray(e.image), self._now()), self._last_ns)

    def on_estimated(self, e: Any) -> None:
        ns = self._now()
        self._write("/tkc/estimate", m.pose_msg(e.estimate.displacement, ns), ns)
        if e.truth is not None:
            self._write("/tkc/true_offset", m.pose_msg(e.truth, ns), ns)

    def on_iteration(self, e: Any) -> None:
        self._status({"event": "iteration", "iteration": e.iteration, "outcome": e.outcome, "step": e.step,
                      "reason": e.reason, "action": e.record.action, "dP": e.estimate.displacement.as_dict(),
                      "norm_mm": e.estimate.displacement.norm_mm})

    def on_command(self, e: Any) -> None:
        ns = self._now()
        self._write("/tkc/command", m.pose_msg(e.command, ns), ns)

    def on_refusal(self, e: Any) -> None:
        self._status({"event": "refusal", "iteration": e.iteration, "reason": e.reason})

    def on_trial(self, e: Any) -> None:
        ns = self._now()
        if e.image is not None:
            self._write("/tkc/image", m.image_msg(np.asarray(e.image), ns), ns)
        self._write("/tkc/estimate", m.pose_msg(e.estimate.displacement, ns), ns)
        if e.truth is not None:
            self._write("/tkc/true_offset", m.pose_msg(e.truth, ns), ns)
        self._status({"event": "trial", "index": e.index, "trial": e.trial, "kind": e.estimate.kind,
                      "error_mm": e.error_mm, "error_deg": e.error_deg})

    def on_result(self, e: Any) -> None:
        self._status({"event": "result", **e.summary.to_json()})

    def close(self) -> None:
        """Finish the bag (its index and metadata); a ``.mcap`` path gets the finished file."""
        if self._closed:
            return
        self._closed = True
        self.writer.close()
        if self.single:
            (self.folder / f"{self.folder.name}.mcap").replace(self.path)
            shutil.rmtree(self.folder, ignore_errors=True)
