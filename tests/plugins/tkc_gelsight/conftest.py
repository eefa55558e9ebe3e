"""Real video files through OpenCV: each frame encodes its index in a stripe pattern."""
from __future__ import annotations

import os
from pathlib import Path

import cv2
import numpy as np
import pytest


def make_frame(i: int, h: int, w: int) -> np.ndarray:
    """BGR frame: a dark 15 % border, inside it a vertical gradient whose level encodes ``i``."""
    f = np.zeros((h, w, 3), np.uint8)
    dy, dx = int(round(h * 0.15)), int(round(w * 0.15))
    f[dy : h - dy, dx : w - dx] = (40, 120, 200)  # BGR: blue 40, green 120, red 200
    f[dy : h - dy, dx : w - dx, 1] = 10 + 8 * (i % 30)  # frame index in the green channel
    return f


def frame_index(rgb: np.ndarray) -> int:
    h, w = rgb.shape[:2]
    centre = rgb[h // 3 : 2 * h // 3, w // 3 : 2 * w // 3, 1]
    return int(round((float(np.median(centre)) - 10) / 8))


def fake_tree(root: Path, nodes: dict[str, tuple[str, int]], by_id: dict[str, str] | None = None) -> dict:
    """``nodes``: videoN -> (name, index); ``by_id``: link name -> videoN."""
    sys_root, dev_root, by_id_root = root / "sys", root / "dev", root / "dev" / "v4l" / "by-id"
    for node, (name, index) in nodes.items():
        d = sys_root / node
        d.mkdir(parents=True)
        (d / "name").write_text(name + "\n")
        (d / "index").write_text(f"{index}\n")
        dev_root.mkdir(exist_ok=True)
        (dev_root / node).touch()
    by_id_root.mkdir(parents=True, exist_ok=True)
    for link, node in (by_id or {}).items():
        os.symlink(f"../../{node}", by_id_root / link)
    return {"sys_root": str(sys_root), "by_id_root": str(by_id_root), "dev_root": str(dev_root)}


def write_avi(path: Path, n: int, h: int = 616, w: int = 820, fps: float = 25.0) -> Path:
    vw = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"MJPG"), fps, (w, h))
    assert vw.isOpened(), "OpenCV cannot write MJPG .avi here"
    for i in range(n):
        vw.write(make_frame(i, h, w))
    vw.release()
    return path


@pytest.fixture
def avi(tmp_path: Path):
    def _make(n: int = 30, **kw) -> Path:
        return write_avi(tmp_path / f"mini_{n}.avi", n, **kw)

    return _make
