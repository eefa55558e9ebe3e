"""A sensor that plays back the PNG images of a folder (sorted by name), one per capture."""
from __future__ import annotations

from pathlib import Path

from tkc.demo import read_image
from tkc.errors import InputError
from tkc.interfaces import Sensor
from tkc.types import Image


class FolderSensor(Sensor):
    """Args: folder (required: a folder of uint8 RGB PNG frames), loop (start again after the last).

    Not hardware (``is_hardware = False``): it runs under parallel launchers too. Its geometry
    (image size, mm per pixel) is the GelSight Mini's: ``profile`` (docs/sensors.md); a sensor
    that declares none is refused until the user sets ``sensor.profile`` or ``sensor.calibration``."""

    profile = "gelsight_mini"

    def __init__(self, folder: str, loop: bool = True) -> None:
        self.folder, self.loop = Path(folder), bool(loop)
        self._frames: list[Path] = []
        self._next = 0

    def connect(self) -> None:
        if self.is_connected:
            return
        self._frames = sorted(self.folder.glob("*.png")) if self.folder.is_dir() else []
        if not self._frames:
            raise InputError(f"sensor.folder {str(self.folder)!r} holds no PNG images; give a folder of frames")
        self._next = 0
        super().connect()

    def capture(self) -> Image:
        """The next frame, uint8 ``[H, W, 3]`` RGB."""
        if self._next >= len(self._frames):
            if not self.loop:
                raise InputError(f"sensor.folder {str(self.folder)!r}: all {len(self._frames)} frames were captured")
            self._next = 0
        self._next += 1
        return read_image(self._frames[self._next - 1])
