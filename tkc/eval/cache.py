"""Caches that keep re-scoring cheap.

* The **matches cache** (``eval.cache_dir``): the correspondences of every trial for one
  (dataset, descriptor config, correspondence config, keypoints) combination, as ``.npz``. A
  solver sweep or a rerun with other metrics reuses it instead of recomputing descriptors.
* The **predictions** file of each eval job (``predictions.csv`` in its folder): per-trial truth,
  estimate and errors; ``tkc report --gross-mm X`` re-scores from it without any model.
"""
from __future__ import annotations

import csv
import hashlib
import json
from pathlib import Path
from typing import Any, Mapping, Sequence

import numpy as np

from tkc import registry
from tkc.fsutil import atomic_path
from tkc.records import TrialRecord, read_trials

CACHE_VERSION = 2  # 2: keys include the plugins' distributions, versions and code
PREDICTION_COLUMNS = TrialRecord.COLUMNS  # the columns of predictions.csv, in order


def matches_key(dataset_fingerprint: str, descriptor: Mapping[str, Any], correspondence: Mapping[str, Any],
                keypoints_uv: np.ndarray) -> str:
    """Cache key of one matching configuration on one dataset: the dataset, the resolved configs of
    the stages whose output is cached (descriptor with its preprocessing, correspondence), the
    keypoints, and each of those plugins' distribution, version and code hash
    (:func:`tkc.registry.fingerprint`) -- reinstalling a changed plugin is a cache miss."""
    plugins = [registry.fingerprint(kind, str(node.get("name"))) for kind, node in
               (("descriptor", descriptor), ("correspondence", correspondence)) if node.get("name")]
    blob = json.dumps({"v": CACHE_VERSION, "data": dataset_fingerprint, "descriptor": dict(descriptor),
                       "correspondence": dict(correspondence), "plugins": plugins,
                       "keypoints": np.round(np.asarray(keypoints_uv, dtype=np.float64), 3).tolist()},
                      sort_keys=True, default=str)
    return hashlib.sha1(blob.encode()).hexdigest()[:20]


class MatchesCache:
    """``.npz`` files under ``root``: ``current_uv [N, K, 2]``, ``scores [N, K]``, ``done [N]``,
    ``describe_s [N]``, ``match_s [N]`` and ``heatmaps_<i>`` for the trials that get pictures."""

    def __init__(self, root: str | Path | None) -> None:
        self.root = Path(root) if root else None

    def path(self, key: str) -> Path | None:
        return self.root / f"matches-{key}.npz" if self.root else None

    def load(self, key: str) -> dict[str, np.ndarray] | None:
        p = self.path(key)
        if p is None or not p.is_file():
            return None
        try:
            with np.load(p) as z:
                return {k: z[k] for k in z.files}
        except (OSError, ValueError):
            return None  # a damaged cache entry is recomputed

    def save(self, key: str, arrays: Mapping[str, np.ndarray]) -> Path | None:
        p = self.path(key)
        if p is None:
            return None
        with atomic_path(p) as tmp:  # parallel jobs with the same key never see half a file
            np.savez_compressed(tmp, **{k: np.asarray(v) for k, v in arrays.items()})
        return p


def write_predictions(path: str | Path, rows: Sequence[Mapping[str, Any]]) -> Path:
    path = Path(path)
    with atomic_path(path) as tmp, tmp.open("w", newline="") as f:  # whole or absent
        w = csv.DictWriter(f, fieldnames=PREDICTION_COLUMNS, extrasaction="ignore")
        w.writeheader()
        w.writerows(rows)
    return path


def read_predictions(path: str | Path) -> list[dict[str, Any]]:
    """Rows of a predictions.csv with numbers parsed (:class:`tkc.records.TrialRecord`; an empty
    number is NaN, ``visible`` only when recorded); a damaged row is left out with one warning."""
    nan = float("nan")
    out = []
    for t in read_trials(path):
        row: dict[str, Any] = {k: v for k, v in t.to_json().items() if k not in ("format", "version")}
        for k in ("true_x_mm", "true_z_mm", "true_theta_deg", "x_mm", "z_mm", "theta_deg", "error_mm",
                  "error_deg", "residual_mm", "min_score"):
            row[k] = float(row[k]) if row.get(k) is not None else nan
        row["confident"] = bool(t.confident)
        out.append(row)
    return out
