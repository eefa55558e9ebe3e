"""Find a GelSight Mini's video node by name or serial, never by a fragile bare index.

Each Mini creates two V4L2 nodes with the same name: the video node (``index`` 0) and a
metadata node (``index`` 1). Two places name them:

* ``/dev/v4l/by-id/usb-<vendor>_GelSight_Mini_<serial>...-video-index0`` (udev symlinks);
* ``/sys/class/video4linux/videoN/name`` (e.g. "GelSight Mini R0B 28DJ-3ENE") with
  ``/sys/class/video4linux/videoN/index``.

The roots are arguments so tests can point them at a fake tree.
"""
from __future__ import annotations

import os
import re
from dataclasses import dataclass
from pathlib import Path

from tkc.errors import ConfigError, HardwareError

SYS_ROOT = "/sys/class/video4linux"
BY_ID_ROOT = "/dev/v4l/by-id"
DEV_ROOT = "/dev"
DEFAULT_NAME = "GelSight Mini"


@dataclass(frozen=True)
class VideoDevice:
    """One V4L2 video node: ``path`` (e.g. /dev/video2), its ``label`` and where it was found."""

    path: str
    label: str
    source: str


def _norm(s: str) -> str:
    """Lower case without separators, so "GelSight Mini", "GelSight_Mini" and "gelsightmini" match."""
    return re.sub(r"[^0-9a-z]", "", s.lower())


def _matches(label: str, name: str, serial: str | None) -> bool:
    lab = _norm(label)
    return _norm(name) in lab and (not serial or _norm(serial) in lab)


def _video_number(path: str) -> int:
    m = re.search(r"(\d+)$", path)
    return int(m.group(1)) if m else 1 << 30


def scan_by_id(by_id_root: str | os.PathLike = BY_ID_ROOT, dev_root: str | os.PathLike = DEV_ROOT) -> list[VideoDevice]:
    """Every ``*-video-index0`` link under ``by_id_root`` (video nodes only), resolved."""
    root = Path(by_id_root)
    out = []
    if not root.is_dir():
        return out
    for link in sorted(root.iterdir()):
        if not link.name.endswith("-video-index0"):
            continue  # index1 and up are metadata nodes
        target = os.readlink(link) if link.is_symlink() else str(link)
        # links are relative ("../../video2"); keep the node name and put it under dev_root
        out.append(VideoDevice(str(Path(dev_root) / Path(target).name), link.name, str(link)))
    return out


def scan_sysfs(sys_root: str | os.PathLike = SYS_ROOT, dev_root: str | os.PathLike = DEV_ROOT) -> list[VideoDevice]:
    """Every V4L2 video node listed under ``sys_root`` whose ``index`` is 0 (or has no index file)."""
    root = Path(sys_root)
    out = []
    if not root.is_dir():
        return out
    for node in sorted(root.glob("video*"), key=lambda p: _video_number(p.name)):
        try:
            label = (node / "name").read_text().strip()
        except OSError:
            continue
        idx_file = node / "index"
        if idx_file.exists():
            try:
                if int(idx_file.read_text().strip() or 0) != 0:
                    continue  # the metadata node
            except ValueError:
                pass
        out.append(VideoDevice(str(Path(dev_root) / node.name), label, str(node)))
    return out


def find_devices(
    name: str = DEFAULT_NAME,
    serial: str | None = None,
    sys_root: str | os.PathLike = SYS_ROOT,
    by_id_root: str | os.PathLike = BY_ID_ROOT,
    dev_root: str | os.PathLike = DEV_ROOT,
) -> list[VideoDevice]:
    """Video nodes whose name (and serial, if given) match, one per node, by-id first."""
    found: dict[str, VideoDevice] = {}
    for dev in scan_by_id(by_id_root, dev_root) + scan_sysfs(sys_root, dev_root):
        if _matches(dev.label, name, serial):
            found.setdefault(dev.path, dev)
    return sorted(found.values(), key=lambda d: _video_number(d.path))


def find_device(
    name: str = DEFAULT_NAME,
    serial: str | None = None,
    sys_root: str | os.PathLike = SYS_ROOT,
    by_id_root: str | os.PathLike = BY_ID_ROOT,
    dev_root: str | os.PathLike = DEV_ROOT,
) -> VideoDevice:
    """The one matching video node.

    Raises:
        HardwareError: none found (says where it looked and what to do).
        ConfigError: several found and no serial to choose (lists them).
    """
    devs = find_devices(name, serial, sys_root, by_id_root, dev_root)
    if not devs:
        others = [f"{d.path} ({d.label})" for d in scan_sysfs(sys_root, dev_root)]
        what = f"{name!r}" + (f" with serial {serial!r}" if serial else "")
        raise HardwareError(
            f"no camera named {what} found in {by_id_root} or {sys_root} "
            f"(video cameras present: {', '.join(others) or 'none'}); plug the sensor in, check "
            f"'v4l2-ctl --list-devices', or set sensor.device=/dev/videoN"
        )
    if len(devs) > 1:
        listing = ", ".join(f"{d.path} ({d.label})" for d in devs)
        raise ConfigError(
            f"{len(devs)} cameras match {name!r}: {listing}; choose one with sensor.serial=SERIAL or sensor.device=PATH"
        )
    return devs[0]
