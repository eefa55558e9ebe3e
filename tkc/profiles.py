"""Sensor profiles: the geometry a sensor delivers, by name (``sensor.profile=digit``).

A profile is a :class:`~tkc.geometry.SensorCalibration` (image size, mm per pixel, the rotation
centre, the axes) plus the sensor's frame rate and a description. It gives the defaults of
``sensor.calibration``: keys of ``sensor.calibration`` that a config or ``tkc calibrate`` set to
another value than the GelSight Mini's default win over the profile's (a measured calibration is
always more exact than a datasheet). The simulator renders at the chosen geometry
(:mod:`tkc_sim`: the world samples the object at these pixels; the Taxim optics are the Mini's).

Built-in: ``gelsight_mini`` (the default) and ``digit`` (320 x 240 at 60 fps). Another sensor is
one :func:`register` call, or simply its measured ``sensor.calibration`` (docs/sensors.md).
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Mapping

import numpy as np

from tkc import registry
from tkc.errors import ConfigError
from tkc.geometry import SensorCalibration

DEFAULT = "gelsight_mini"


@dataclass(frozen=True)
class SensorProfile:
    """A sensor's geometry.

    Attributes:
        name: what ``sensor.profile`` selects.
        calibration: the delivered image's geometry (pixels, mm per pixel, centre, axes).
        fps: frames per second the sensor delivers.
        description: one line for listings.
        optics: how the simulator's optics relate to this sensor's (where they are approximate).
    """

    name: str
    calibration: SensorCalibration
    fps: float
    description: str
    optics: str

    @property
    def field_mm(self) -> tuple[float, float]:
        """Imaged area ``(width_mm, height_mm)``."""
        return self.calibration.field_mm


PROFILES: dict[str, SensorProfile] = {}


def register(profile: SensorProfile) -> None:
    """Add (or replace) a profile; ``sensor.profile=NAME`` then selects it."""
    PROFILES[profile.name] = profile


register(SensorProfile(
    DEFAULT, SensorCalibration(), 25.0,
    "GelSight Mini: 240x320 px after the vendor crop and resize, 0.0634 mm/px (vendor figure), 20.3 x 15.2 mm",
    "exact: Taxim's polynomial table and no-contact frame of a real GelSight Mini"))
register(SensorProfile(
    "digit", SensorCalibration(mm_per_px=(0.04, 0.04), center_px=(159.5, 119.5), image_size=(240, 320)), 60.0,
    "DIGIT (Meta / GelSight): 320x240 px at 60 fps, about 0.04 mm/px, 12.8 x 9.6 mm",
    "approximate: the DIGIT geometry (pixels, field) with the GelSight Mini's optics (Taxim table and background "
    "frame resized): colours, shading and noise are the Mini's, not a DIGIT's"))


def get(name: str | None) -> SensorProfile:
    """The profile ``name`` (None = the default), or a ConfigError listing the known ones."""
    key = DEFAULT if name is None else str(name)
    if key not in PROFILES:
        raise ConfigError(f"unknown sensor.profile {key!r}; the profiles are: {', '.join(sorted(PROFILES))} "
                          f"(or measure your sensor's sensor.calibration with 'tkc calibrate')")
    return PROFILES[key]


#: ``sensor.profile`` when the config names none: the sensor's declared one (``Sensor.profile``)
DECLARED = object()
#: what a sensor must declare (unless ``sensor.profile`` names a profile)
GEOMETRY_KEYS = ("mm_per_px", "image_size")


def declared_profile(sensor: str) -> str | None:
    """The profile sensor plugin ``sensor`` declares (its class attribute ``profile``), else None."""
    try:
        p = getattr(registry.load("sensor", sensor), "profile", None)
    except Exception:  # noqa: BLE001 - a broken plugin is reported where it is built
        return DEFAULT
    return p if isinstance(p, str) else None


def sensor_geometry(node: Mapping[str, Any]) -> SensorCalibration:
    """The calibration of a ``sensor`` config node (``name``, ``profile``, ``calibration``): the node's
    profile (else the plugin's declared one) with ``calibration`` over it.

    Raises:
        ConfigError: a sensor that declares no geometry (no profile, no ``sensor.calibration``
            mm_per_px and image_size): one sentence naming the options to set.
    """
    name = str(node.get("name", ""))
    profile = node["profile"] if "profile" in node else (declared_profile(name) if name else DEFAULT)
    return calibration_of(profile, node.get("calibration"), sensor=name)


def calibration_of(profile: str | None, calibration: Mapping[str, Any] | None, sensor: str | None = None
                   ) -> SensorCalibration:
    """The sensor's calibration: ``profile``'s, with the keys of ``calibration`` that differ from
    the default (GelSight Mini) values applied over it; with no profile (None), ``calibration``
    alone, which must then give ``mm_per_px`` and ``image_size`` (``center_px`` defaults to the
    image's centre). A key set to null in ``calibration`` is not given."""
    if calibration is not None and not isinstance(calibration, Mapping):
        return SensorCalibration.from_config(calibration)  # its own one-sentence error
    calibration = {k: v for k, v in dict(calibration or {}).items() if v is not None}
    if profile is None:
        missing = [k for k in GEOMETRY_KEYS if k not in calibration]
        if missing:
            who = f"sensor {sensor!r}" if sensor else "the sensor"
            raise ConfigError(
                f"{who} declares no geometry (image size and mm per pixel; no sensor.profile, no sensor.calibration."
                f"{' and sensor.calibration.'.join(missing)}); set sensor.profile (one of: {', '.join(sorted(PROFILES))}) "
                f"or sensor.calibration.mm_per_px and sensor.calibration.image_size (measure them with 'tkc calibrate'; "
                f"a plugin declares its own with the class attribute 'profile', docs/sensors.md)")
        if "center_px" not in calibration:
            h, w = SensorCalibration.from_config({"image_size": calibration["image_size"]}).image_size
            calibration["center_px"] = [(w - 1) / 2.0, (h - 1) / 2.0]
        return SensorCalibration.from_config(calibration)
    base = get(profile).calibration
    given = SensorCalibration.from_config(calibration).as_dict()  # checked, normalised (scalar mm_per_px ...)
    default = SensorCalibration().as_dict()
    merged = {**base.as_dict(), **{k: v for k, v in given.items() if v != default[k]}}  # checked values
    return SensorCalibration(mm_per_px=tuple(merged["mm_per_px"]), center_px=tuple(merged["center_px"]),
                             axes=tuple(tuple(r) for r in merged["axes"]), image_size=tuple(merged["image_size"]))


def _geometry(c: SensorCalibration) -> str:
    h, w = c.image_size
    su, sv = c.mm_per_px
    return f"{w}x{h} px, {su:g}" + (f"/{sv:g}" if sv != su else "") + " mm/px"


def check_same_sensor(demo: SensorCalibration, sensor: SensorCalibration, where: str, tol: float = 0.1) -> None:
    """Refuse a demonstration of another sensor's geometry: another image size, or mm per pixel
    differing by more than ``tol`` (10 %: a refined calibration of the same sensor differs less).

    Raises:
        ConfigError: one sentence naming both geometries and the profile that fits the demonstration.
    """
    ratio = [a / b for a, b in zip(demo.mm_per_px, sensor.mm_per_px)]
    if tuple(demo.image_size) == tuple(sensor.image_size) and all(abs(r - 1.0) <= tol for r in ratio):
        return check_same_mount(demo, sensor, where)
    fits = [p.name for p in PROFILES.values() if tuple(p.calibration.image_size) == tuple(demo.image_size)
            and all(abs(a / b - 1.0) <= tol for a, b in zip(demo.mm_per_px, p.calibration.mm_per_px))]
    hint = f"sensor.profile={fits[0]}" if fits else "the demonstration's sensor.calibration"
    raise ConfigError(f"{where} was recorded at {_geometry(demo)} but the sensor is configured at {_geometry(sensor)} "
                      f"(sensor.profile, sensor.calibration): another sensor's geometry; record a demonstration with "
                      f"this sensor, or configure the demonstration's ({hint})")


def _values(v: Any) -> str:
    """``[[1, 0], [0, -1]]``: a calibration value as the config writes it (no spaces: an override)."""
    if isinstance(v, (tuple, list)):
        return "[" + ",".join(_values(x) for x in v) + "]"
    return f"{float(v):g}"


def check_same_mount(demo: SensorCalibration, sensor: SensorCalibration, where: str, center_tol_px: float = 0.5,
                     axes_tol: float = 1e-3) -> None:
    """Refuse a demonstration whose mount (``axes``) or rotation centre (``center_px``) differs from
    the sensor config's, at the same image size and mm per pixel: its keypoints' millimetres, and so
    every dP, would be of another frame (before: the demonstration's silently won).

    Raises:
        ConfigError: one sentence naming both values of each key that differs and how to agree.
    """
    differ = []
    if any(abs(a - b) > center_tol_px for a, b in zip(demo.center_px, sensor.center_px)):
        differ.append("center_px")
    if not np.allclose(np.asarray(demo.axes, float), np.asarray(sensor.axes, float), atol=axes_tol):
        differ.append("axes")
    if not differ:
        return
    said = " and ".join(f"{k} {_values(getattr(demo, k))}" for k in differ)
    conf = " and ".join(f"{k} {_values(getattr(sensor, k))}" for k in differ)
    fix = " ".join(f"sensor.calibration.{k}={_values(getattr(demo, k))}" for k in differ)
    raise ConfigError(f"{where} was recorded with {said} but the sensor is configured with {conf} (sensor.profile, "
                      f"sensor.calibration): another mount or calibration of the sensor; re-record the demonstration with this sensor, or set {fix} (the demonstration's)")
