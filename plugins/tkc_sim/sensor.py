"""The simulated tactile sensor: renders the world's contact in the GelSight Mini geometry."""
from __future__ import annotations

from tkc.interfaces import Sensor
from tkc.registry import BuildContext
from tkc.types import Image
from tkc_sim.optics import Renderer
from tkc_sim.world import get_world


class SimSensor(Sensor):
    """Args: optics options of :class:`tkc_sim.optics.Renderer` (gel_sigma_mm, gain, noise_std)."""

    def __init__(self, context: BuildContext, gel_sigma_mm: float = 0.12, gain: float = 160.0,
                 noise_std: float = 1.0) -> None:
        self.world = get_world(context)
        c = self.world.calibration
        self.renderer = Renderer(c.image_size, c.mm_per_px, gel_sigma_mm=gel_sigma_mm, gain=gain, noise_std=noise_std)
        self.rng = context.rng("sim.sensor")

    def capture(self) -> Image:
        return self.renderer.render(self.world.indentation_mm(), self.rng)
