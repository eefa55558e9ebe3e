"""The evaluation dataset: a demonstration, current images and their ground-truth dP.

On disk (format version 1), a folder::

    DATASET/
      dataset.json   {"format": "tkc-dataset", "version": 1, "task": "gear", "source": "sim" | "robot",
                      "created": ISO-8601, ...free extra keys (protocol, renderer, notes)}
      demo/          a tkc demonstration folder (demo.json + goal.png, see tkc.demo)
      images/        000000.png, 000001.png, ... current images, RGB, the demonstration's size
      trials.csv     trial,image,x_mm,z_mm,theta_deg

``image`` is relative to the dataset folder. ``(x_mm, z_mm, theta_deg)`` is the ground-truth dP
of that image: the gripper's offset from the demonstrated grasp in the gripper frame (on a robot,
from its kinematics), the same quantity as :attr:`tkc.types.Estimate.displacement`, so eq. (1)
compares like with like. :class:`DatasetWriter` appends and flushes one trial at a time, so a
recording that stops halfway leaves a valid dataset of the trials so far.
"""
from __future__ import annotations

import csv
import datetime as _dt
import hashlib
import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Iterable, Mapping

import numpy as np

from tkc.demo import Demonstration, read_image, write_image
from tkc.fsutil import inside
from tkc.errors import InputError
from tkc.types import Image, Pose2D

FORMAT = "tkc-dataset"
VERSION = 1
COLUMNS = ("trial", "image", "x_mm", "z_mm", "theta_deg")
SOURCES = ("sim", "robot")


@dataclass(frozen=True)
class Trial:
    """One current image and its true dP (mm, mm, deg)."""

    trial: int
    image: str
    x_mm: float
    z_mm: float
    theta_deg: float

    @property
    def offset(self) -> Pose2D:
        return Pose2D(self.x_mm, self.z_mm, self.theta_deg)


@dataclass
class Dataset:
    """A dataset read from disk (images are loaded on demand)."""

    root: Path
    meta: dict[str, Any]
    demo: Demonstration
    trials: list[Trial] = field(default_factory=list)

    def __len__(self) -> int:
        return len(self.trials)

    @property
    def task(self) -> str:
        return str(self.meta.get("task", ""))

    @property
    def planned(self) -> int | None:
        """The trials its protocol planned (``protocol.trials``), if it says."""
        n = (self.meta.get("protocol") or {}).get("trials") if isinstance(self.meta.get("protocol"), Mapping) else None
        return n if isinstance(n, int) and not isinstance(n, bool) else None

    @property
    def partial(self) -> str | None:
        """Why the dataset holds fewer trials than it planned (its writing was interrupted, or the
        process was killed: ``trials.csv`` shorter than ``protocol.trials``), else None."""
        planned = self.planned
        if self.meta.get("interrupted"):
            return f"its writing was interrupted after {len(self)}" + (f" of {planned} trials" if planned else " trials")
        if planned is not None and planned != len(self):
            return f"it holds {len(self)} of the {planned} trials of its protocol (its writing stopped early)"
        return None

    def image(self, i: int) -> Image:
        """The current image of trial index ``i`` (uint8 ``[H, W, 3]`` RGB), size-checked."""
        t = self.trials[i]
        img = read_image(self.root / t.image)
        if img.shape != self.demo.image.shape:
            raise InputError(
                f"dataset image {t.image!r} is {'x'.join(map(str, img.shape))} but the demonstration's goal image is "
                f"{'x'.join(map(str, self.demo.image.shape))}; record all images with the same sensor settings"
            )
        return img

    def truth(self) -> np.ndarray:
        """``[N, 3]`` true dP (x_mm, z_mm, theta_deg)."""
        return np.array([[t.x_mm, t.z_mm, t.theta_deg] for t in self.trials], dtype=np.float64).reshape(-1, 3)

    def fingerprint(self) -> str:
        """A short hash of the demonstration, the trial table and the image files' sizes (cache key)."""
        h = hashlib.sha1()
        for rel in ("demo/demo.json", "demo/goal.png", "trials.csv"):
            p = self.root / rel
            h.update(p.read_bytes() if p.is_file() else b"")
        for t in self.trials:
            p = self.root / t.image
            h.update(f"{t.image}:{p.stat().st_size if p.is_file() else -1};".encode())
        return h.hexdigest()[:16]


class DatasetWriter:
    """Writes a dataset one trial at a time (simulator or robot recording).

    Args:
        root: the dataset folder; must not already hold a dataset unless ``overwrite``.
        demo: the demonstration the offsets are measured from.
        source: "sim" or "robot".
        extra: more keys for dataset.json (protocol, renderer, notes...).
    """

    def __init__(self, root: str | Path, demo: Demonstration, source: str = "sim",
                 extra: Mapping[str, Any] | None = None, overwrite: bool = False) -> None:
        self.root = Path(root)
        if source not in SOURCES:
            raise InputError(f"dataset source must be one of {SOURCES}, got {source!r}")
        if (self.root / "dataset.json").exists() and not overwrite:
            raise InputError(f"{str(self.root)!r} already holds a dataset; choose another folder or remove it first")
        if self.root.exists() and any(self.root.iterdir()) and not (self.root / "dataset.json").exists():
            raise InputError(f"{str(self.root)!r} exists and is not empty; give a new folder for the dataset")
        from tkc.fsutil import make_dirs, open_nofollow

        for name in ("images", "demo", "trials.csv", "dataset.json"):  # before anything is deleted or written
            inside(self.root, name)  # a symbolic link (also a loop) is refused: the old dataset is kept
        if overwrite and (self.root / "dataset.json").exists():
            import shutil

            for name in ("images", "demo"):
                if (self.root / name).is_dir():
                    shutil.rmtree(self.root / name)  # not links (checked): rmtree never leaves the folder
        self.root.mkdir(parents=True, exist_ok=True)
        self.meta = {"format": FORMAT, "version": VERSION, "task": demo.task, "source": source,
                     "created": _dt.datetime.now().isoformat(timespec="seconds"), **dict(extra or {})}
        from tkc.fsutil import atomic_write_text, json_text

        atomic_write_text(self.root / "dataset.json", json_text(self.meta, indent=2))
        demo.save(make_dirs(self.root, "demo"))
        make_dirs(self.root, "images")
        self.demo = demo
        self._csv = open_nofollow(self.root / "trials.csv", binary=True)
        self._row(COLUMNS)
        self.n = 0

    def _row(self, values: Any) -> None:
        """One trials.csv row, appended whole or not at all (a full disk never tears it)."""
        import io

        from tkc.fsutil import append_whole

        buf = io.StringIO()
        csv.writer(buf).writerow(values)
        append_whole(self._csv, buf.getvalue().encode())

    def add(self, image: Image, offset: Pose2D) -> Trial:
        """Append one current image with its true dP; flushed to disk before returning."""
        image = np.asarray(image)
        if image.shape != self.demo.image.shape:
            raise InputError(
                f"image {'x'.join(map(str, image.shape))} differs from the demonstration's "
                f"{'x'.join(map(str, self.demo.image.shape))}; record with the same sensor settings"
            )
        rel = f"images/{self.n:06d}.png"
        t = Trial(self.n, rel, float(offset.x_mm), float(offset.z_mm), float(offset.theta_deg))
        row_written = False
        try:
            write_image(inside(self.root, rel), image)
            self._row([t.trial, t.image, f"{t.x_mm:.6f}", f"{t.z_mm:.6f}", f"{t.theta_deg:.6f}"])
            row_written = True
        except BaseException:  # Ctrl-C or a write error between the image and its row: no image without a row
            if not row_written:
                (self.root / rel).unlink(missing_ok=True)
            raise
        self.n += 1
        return t

    def close(self) -> None:
        if not self._csv.closed:
            self._csv.close()

    def mark_interrupted(self) -> None:
        """Say in dataset.json that the writing stopped early (``"interrupted": true``,
        ``"trials_written"``): a reader (``tkc eval``) then calls the dataset partial. A write that
        fails (a full disk) leaves dataset.json as it was; ``protocol.trials`` still tells."""
        from tkc.fsutil import atomic_write_text, json_text

        self.meta.update(interrupted=True, trials_written=self.n)
        try:
            atomic_write_text(self.root / "dataset.json", json_text(self.meta, indent=2))
        except OSError:
            pass

    def __enter__(self) -> "DatasetWriter":
        return self

    def __exit__(self, exc_type: Any, exc: Any, tb: Any) -> None:
        self.close()
        if exc_type is not None:  # Ctrl-C, a signal, a full disk, a sensor error: a valid dataset of fewer trials
            self.mark_interrupted()


def write_dataset(root: str | Path, demo: Demonstration, images: Iterable[Image], offsets: Iterable[Pose2D],
                  source: str = "sim", extra: Mapping[str, Any] | None = None, overwrite: bool = False) -> Path:
    """Write a whole dataset; returns its folder."""
    with DatasetWriter(root, demo, source, extra, overwrite) as w:
        for img, off in zip(images, offsets, strict=True):
            w.add(img, off)
    return Path(root)


def _trial(row: Mapping[str, Any], line: int, csv_path: Path, root: Path) -> Trial:
    """One trials.csv row, each field checked: one sentence naming the line, column and value."""
    where = f"{str(csv_path)!r} line {line}"
    vals: dict[str, Any] = {}
    for col in COLUMNS:
        v = row.get(col)
        if v is None or str(v).strip() == "":
            raise InputError(f"{where}: column {col!r} is empty; every row needs {','.join(COLUMNS)}")
        v = str(v).strip()
        if col == "image":  # a path inside the dataset folder: never an absolute path or '..'
            from tkc.fsutil import relative_inside

            relative_inside(v, f"{where}: column 'image'", "a path inside the dataset folder such as 'images/000000.png'")
            vals[col] = v
            continue
        try:
            vals[col] = int(v) if col == "trial" else float(v)
        except ValueError:
            raise InputError(f"{where}: column {col!r} holds {v!r}; expected "
                             f"{'an integer trial number' if col == 'trial' else 'a number'}") from None
        if col != "trial" and not np.isfinite(vals[col]):
            raise InputError(f"{where}: column {col!r} holds {v!r}; expected a finite number")
    t = Trial(**vals)
    img = root / t.image
    if not img.is_file():
        raise InputError(f"dataset image {str(img)!r} ({str(csv_path)!r} line {line}) does not exist")
    return t


def read_dataset(root: str | Path) -> Dataset:
    """Read and validate a dataset folder, or raise InputError saying what is wrong."""
    root = Path(root)
    meta_path = root / "dataset.json"
    if not meta_path.is_file():
        raise InputError(
            f"no dataset at {str(root)!r} (expected {str(meta_path)!r}); generate one with "
            f"'tkc dataset OUT --task gear' or record one on the robot"
        )
    try:
        meta = json.loads(meta_path.read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as e:
        raise InputError(f"{str(meta_path)!r} is not valid JSON ({e}); regenerate the dataset") from None
    from tkc.schema import check_dataset_meta

    meta = check_dataset_meta(meta, meta_path)  # every field's type: one sentence naming it
    demo = Demonstration.load(root / "demo")
    csv_path = root / "trials.csv"
    if not csv_path.is_file():
        raise InputError(f"dataset {str(root)!r} has no trials.csv; it needs columns {','.join(COLUMNS)}")
    trials: list[Trial] = []
    try:
        with csv_path.open(newline="") as f:
            r = csv.DictReader(f)
            missing = [c for c in COLUMNS if c not in (r.fieldnames or [])]
            if missing:
                raise InputError(f"{str(csv_path)!r} lacks column(s) {missing}; the columns are {','.join(COLUMNS)}")
            for line, row in enumerate(r, start=2):
                trials.append(_trial(row, line, csv_path, root))
    except (csv.Error, UnicodeDecodeError) as e:
        raise InputError(f"{str(csv_path)!r} is not a readable CSV file ({e}); regenerate the dataset") from None
    ids = [t.trial for t in trials]
    if len(set(ids)) != len(ids):
        raise InputError(f"{str(csv_path)!r} repeats trial numbers; each trial must appear once")
    return Dataset(root=root, meta=meta, demo=demo, trials=trials)
