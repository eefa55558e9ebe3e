"""The simulated tactile sensor: renders the world's contact in the GelSight Mini geometry."""
from __future__ import annotations

import functools
from typing import Annotated

import torch

from tkc.errors import ConfigError
from tkc.settings import Range, checked
from tkc.shape import SHARED_CALIBRATION
from tkc.interfaces import Sensor
from tkc.registry import BuildContext
from tkc.types import Image
from tkc_sim.optics import Renderer
from tkc_sim.presses import sim_calibration
from tkc_sim.world import TASK_NODES, get_world


class SimSensor(Sensor):
    """A simulated GelSight Mini: Taxim optics with the real sensor's calibration.

    Args:
        background: ``taxim_mini`` (real frame), ``synthetic`` or a path to your sensor's
            no-contact frame (PNG / NPY RGB).
        flat_reference, deform, contact_gain: optics options of :class:`tkc_sim.optics.Renderer`.
        noise_std: per-frame noise, levels.
        pattern_std, offset_std, gain_std: per-capture (per grasp) smooth offset, channel offset
            and gain drift.
        mjpg_quality: JPEG round trip quality 1..100 (0 = off).
        supersample: sub-samples per pixel side when sampling the object (anti-aliased edges).
        calibration_file: another Taxim calibration (``tools/sim_taxim_data.py``).
        threads: torch threads while rendering (0 = torch's setting); the work per op is small,
            so one thread is as fast and is not slowed down by other jobs on a busy machine.
    A new capture state (offset pattern, gain) is drawn at every grasp, as when a real sensor's
    illumination and gel settle differently after each closing.
    """

    profile = "gelsight_mini"  # the geometry it delivers by default (tkc.profiles; sensor.profile=... overrides)
    task_nodes = TASK_NODES  # task.object: checked in the config's one pass (tkc.settings.validate)

    @checked("sensor")
    def __init__(self, context: BuildContext, background: str = "taxim_mini", flat_reference: bool = True,
                 deform: bool = True, contact_gain: Annotated[float, Range(ge=0)] = 1.0,
                 noise_std: Annotated[float, Range(ge=0)] = 0.9, pattern_std: Annotated[float, Range(ge=0)] = 1.2,
                 offset_std: Annotated[float, Range(ge=0)] = 1.2, gain_std: Annotated[float, Range(ge=0)] = 0.01,
                 mjpg_quality: Annotated[int, Range(ge=0, le=100)] = 0,
                 supersample: Annotated[int, Range(ge=1, le=8)] = 2, calibration_file: str | None = None,
                 threads: Annotated[int, Range(ge=0)] = 1) -> None:
        self.world = get_world(context)
        c = self.world.calibration
        self.supersample = supersample
        self.threads = threads
        optics = dict(image_size=tuple(c.image_size), mm_per_px=tuple(c.mm_per_px), background=background,
                      flat_reference=flat_reference, deform=deform, contact_gain=contact_gain, noise_std=noise_std,
                      pattern_std=pattern_std, offset_std=offset_std, gain_std=gain_std,
                      mjpg_quality=mjpg_quality, calibration_file=calibration_file)
        self.renderer = Renderer(**optics)
        # the gel calibration of these optics, for plugins that reconstruct shape (descriptor=shape
        # without a calibration file): built from simulated ball presses on first use, once per process
        context.shared[SHARED_CALIBRATION] = functools.partial(sim_calibration, optics)
        self.rng = context.rng("sim.sensor")
        self._capture_of = -1

    def capture(self) -> Image:
        saved = torch.get_num_threads()
        if self.threads:
            torch.set_num_threads(self.threads)
        try:
            if self.world.grasp_count != self._capture_of:
                self.renderer.new_capture(self.rng)
                self._capture_of = self.world.grasp_count
            return self.renderer.render(self.world.indentation_mm(self.supersample, self.renderer.margin_px), self.rng)
        finally:
            torch.set_num_threads(saved)
