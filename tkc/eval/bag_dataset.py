"""``tkc dataset OUT --bag BAG --offsets CSV --demo DEMO``: an evaluation dataset (tkc.eval.dataset)
from a bag's image topic and a CSV of the true offsets of its images, for ``tkc eval``.

The CSV has the columns ``x_mm,z_mm,theta_deg`` (the true dP of each image, in the gripper frame:
docs/conventions.md) and optionally ``index``: the image's 0-based position on the topic. Without
``index`` the rows are the topic's images in recording order, one row each. Images go through the
replay sensor's crop and resize to the demonstration's size: the images are read by that sensor
(``sensor=replay``, through the registry), so they are exactly what a replay of the bag delivers.
"""
from __future__ import annotations

import csv
import math
from pathlib import Path
from typing import Any

from tkc import registry
from tkc.demo import Demonstration
from tkc.errors import InputError
from tkc.eval.dataset import DatasetWriter
from tkc.types import Pose2D

COLUMNS = ("x_mm", "z_mm", "theta_deg")


def read_offsets(path: str | Path) -> list[tuple[int | None, Pose2D]]:
    """``[(index or None, true dP)]`` of an offsets CSV; one sentence per malformed row."""
    p = Path(path)
    if not p.is_file():
        raise InputError(f"offsets CSV {str(p)!r} does not exist; give a CSV with columns x_mm,z_mm,theta_deg")
    out: list[tuple[int | None, Pose2D]] = []
    try:
        with p.open(newline="") as f:
            r = csv.DictReader(f)
            missing = [c for c in COLUMNS if c not in (r.fieldnames or [])]
            if missing:
                raise InputError(f"offsets CSV {str(p)!r} lacks column(s) {', '.join(missing)}; its columns must be "
                                 f"x_mm,z_mm,theta_deg (and optionally index)")
            has_index = "index" in (r.fieldnames or [])
            for line, row in enumerate(r, start=2):
                out.append(_row(row, line, p, has_index))
    except (csv.Error, UnicodeDecodeError) as e:
        raise InputError(f"offsets CSV {str(p)!r} is not a readable CSV file ({e})") from None
    if not out:
        raise InputError(f"offsets CSV {str(p)!r} has no rows")
    return out


def _row(row: dict[str, Any], line: int, p: Path, has_index: bool) -> tuple[int | None, Pose2D]:
    vals: dict[str, float] = {}
    for col in (("index",) if has_index else ()) + COLUMNS:
        v = str(row.get(col) or "").strip()
        try:
            x = float(v)
        except ValueError:
            raise InputError(f"offsets CSV {str(p)!r} line {line}: column {col!r} holds {v!r}; expected a "
                             f"{'message index' if col == 'index' else 'finite number'}") from None
        if not math.isfinite(x) or (col == "index" and (x < 0 or not x.is_integer())):
            raise InputError(f"offsets CSV {str(p)!r} line {line}: column {col!r} holds {v!r}; expected a "
                             f"{'message index >= 0' if col == 'index' else 'finite number'}")
        vals[col] = x
    index = int(vals["index"]) if has_index else None
    return index, Pose2D(vals["x_mm"], vals["z_mm"], vals["theta_deg"])


def bag_dataset(out: str | Path, bag: str | Path, offsets: str | Path, demo: str | Path, topic: str | None = None,
                crop: float | None = None, overwrite: bool = False) -> int:
    """Write the dataset ``out``; returns the number of trials."""
    rows = read_offsets(offsets)
    d = Demonstration.load(demo)
    if not Path(bag).exists():
        raise InputError(f"--bag {str(bag)!r} does not exist; give a rosbag2 folder, .mcap or .db3 file")
    sensor = registry.build("sensor", {"name": "replay", "path": str(bag), "topic": topic, "loop": False, "crop": crop,
                                       "output_size": list(d.image_size)}, registry.BuildContext())
    with sensor:
        n = getattr(sensor, "bag_messages", None)
        if n is None:
            raise InputError(f"--bag {str(bag)!r} is not a ROS 2 bag (a rosbag2 folder, .mcap or .db3 file)")
        t = getattr(sensor, "bag_topic", None) or topic
        indexed = rows[0][0] is not None
        if not indexed and len(rows) != n:
            raise InputError(f"offsets CSV {str(offsets)!r} has {len(rows)} rows but topic {t!r} of bag {str(bag)!r} "
                             f"holds {n} images; give one row per image in recording order, or an index column")
        wanted = {i: off for i, off in rows} if indexed else dict(enumerate(off for _, off in rows))
        if len(wanted) != len(rows):
            raise InputError(f"offsets CSV {str(offsets)!r} repeats an index; each image may appear once")
        beyond = [i for i in wanted if i >= n]
        if beyond:
            raise InputError(f"offsets CSV {str(offsets)!r} names image index {min(beyond)} but topic {t!r} of bag "
                             f"{str(bag)!r} holds {n} images (indices 0..{n - 1})")
        extra = {"bag": str(bag), "topic": t, "offsets": str(offsets)}
        with DatasetWriter(out, d, source="robot", extra=extra, overwrite=overwrite) as w:
            for i in range(max(wanted) + 1):
                image = sensor.capture()
                if i in wanted:
                    w.add(image, wanted[i])
        return len(wanted)
