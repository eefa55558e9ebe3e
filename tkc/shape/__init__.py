"""Tactile geometry: calibrate the gel from ball presses, reconstruct height and normals.

    from tkc.shape import Calibration, reconstruct
    calib = Calibration.load("gel.json")
    shape = reconstruct(image, background, calib)      # Shape(height_mm, normals, contact)

A reconstruction model is any object with ``reconstruct(image, background, calibration) ->
Shape``; the default (``poisson``) and others are registered in the ``tkc.reconstruction``
entry-point group (:func:`model`). See docs/shape.md.
"""
from __future__ import annotations

from typing import Any

import numpy as np

from tkc import registry
from tkc.errors import ConfigError
from tkc.shape.calibration import Calibration
from tkc.shape.reconstruction import PoissonReconstruction, Shape
from tkc.shape.scale import calibrate

GROUP = "tkc.reconstruction"
#: key of ``BuildContext.shared`` under which a sensor plugin may offer its gel calibration: a
#: callable ``() -> Calibration`` (the simulator builds one from simulated ball presses).
SHARED_CALIBRATION = "tkc.shape.calibration"
DEFAULT = "poisson"

__all__ = ["Calibration", "PoissonReconstruction", "Shape", "calibrate", "reconstruct", "model", "models", "GROUP", "DEFAULT", "SHARED_CALIBRATION"]


def models() -> list[str]:
    """Names registered in the ``tkc.reconstruction`` entry-point group."""
    return sorted(registry.winners(GROUP))


_MODELS: dict[str, Any] = {}


def model(name: str = DEFAULT) -> Any:
    """A reconstruction model by its registered name (a name clash is decided as for plugins);
    one instance per name and process."""
    if name in _MODELS:
        return _MODELS[name]

    eps = registry.winners(GROUP)
    if name not in eps:
        raise ConfigError(f"unknown reconstruction model {name!r}; available: {', '.join(sorted(eps)) or 'none'} "
                          f"(install the package that provides it)")
    try:
        factory = eps[name].load()
    except Exception as e:  # noqa: BLE001 - a broken plugin is one sentence, not a tkc bug
        dist, version = registry.dist_of(eps[name])
        raise ConfigError(f"reconstruction model {name!r} ({eps[name].value}, from {dist} {version}) failed to "
                          f"import{registry.where(e)}: {type(e).__name__}: {e}") from e
    _MODELS[name] = factory()
    return _MODELS[name]


def reconstruct(image: np.ndarray, background: np.ndarray, calibration: Calibration, using: Any = None) -> Shape:
    """Height and normals of one frame (uint8 RGB ``[H, W, 3]``) against its no-contact
    ``background``; ``using``: a reconstruction model object or registered name (default ``poisson``).

    Raises:
        InputError: the frames' size differs from the calibration's, or the background is another sensor's.
    """
    calibration.check_frame(image, "the image")
    calibration.check_background(background)
    m = model(using or DEFAULT) if using is None or isinstance(using, str) else using
    return m.reconstruct(image, background, calibration)
