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

import dataclasses
import functools
from dataclasses import dataclass
from typing import Annotated, Any, Mapping, Optional

import numpy as np
import pydantic
from pydantic import AfterValidator, BeforeValidator

from tkc import registry
from tkc.errors import ConfigError
from tkc.geometry import SensorCalibration
from tkc.validation import Check, Node, _to_dataclass, config_error, node_model, pyd_type, sentence_error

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


#: what a sensor must declare (unless ``sensor.profile`` names a profile)
GEOMETRY_KEYS = ("mm_per_px", "image_size")


def declared_profile(sensor: str) -> str | None:
    """The profile sensor plugin ``sensor`` declares (its class attribute ``profile``), else None."""
    try:
        p = getattr(registry.load("sensor", sensor), "profile", None)
    except Exception:  # noqa: BLE001 - a broken plugin is reported where it is built
        return DEFAULT
    return p if isinstance(p, str) else None


def _given(cal: Any) -> Any:
    """A calibration mapping as its fields read it (a scalar ``mm_per_px`` is both axes), without
    the keys set to null (not given)."""
    if not isinstance(cal, Mapping):
        return cal
    return {k: v for k, v in SensorCalibration.normalised(cal).items() if v is not None}


#: ``sensor.calibration``: the keys given, each checked against :class:`SensorCalibration`'s field
_CALIBRATION = Annotated[node_model(SensorCalibration), BeforeValidator(_given),
                         AfterValidator(_to_dataclass(SensorCalibration, True))]


def _no_geometry(sensor: str | None, missing: list[str]) -> str:
    who = f"sensor {sensor!r}" if sensor else "the sensor"
    return (f"{who} declares no geometry (image size and mm per pixel; no sensor.profile, no sensor.calibration."
            f"{' and sensor.calibration.'.join(missing)}); set sensor.profile (one of: {', '.join(sorted(PROFILES))}) "
            f"or sensor.calibration.mm_per_px and sensor.calibration.image_size (measure them with 'tkc calibrate'; "
            f"a plugin declares its own with the class attribute 'profile', docs/sensors.md)")


def _merged(sensor: str | None, m: pydantic.BaseModel) -> SensorCalibration:
    """The calibration of a checked ``sensor`` node: the profile's, with the configured keys that
    differ from the default (GelSight Mini) values over it; with no profile (None), the configured
    keys alone, which must give ``mm_per_px`` and ``image_size`` (``center_px`` defaults to the
    image's centre)."""
    profile, cal = m.f_profile, dict(m.f_calibration or {})  # type: ignore[attr-defined]
    if profile is None:
        missing = [k for k in GEOMETRY_KEYS if k not in cal]
        if missing:
            raise sentence_error(_no_geometry(sensor, missing))
        if "center_px" not in cal:
            h, w = cal["image_size"]
            cal["center_px"] = ((w - 1) / 2.0, (h - 1) / 2.0)
        return SensorCalibration(**cal)
    if profile not in PROFILES:  # a plugin's declared profile (a configured one was checked)
        raise sentence_error(f"sensor {sensor!r} declares the profile {profile!r}, which is unknown; "
                             f"the profiles are: {', '.join(sorted(PROFILES))}")
    default = SensorCalibration()
    return dataclasses.replace(get(profile).calibration,
                               **{k: v for k, v in cal.items() if v != getattr(default, k)})


def geometry_schema(sensor: str | None, declared: str | None = DEFAULT) -> tuple[Any, Node]:
    """The schema of a ``sensor`` node's geometry keys, ``{profile, calibration}`` (``profile``
    defaults to ``declared``, the plugin's own): its pydantic type, whose value is the merged
    :class:`SensorCalibration`, and how the formatter names its keys (``sensor.profile``,
    ``sensor.calibration.axes``). :func:`tkc.settings.validate` checks it in the one pass."""
    names = ", ".join(sorted(PROFILES))
    profile = Annotated[Optional[str], Check(lambda p: p is None or p in PROFILES,
                                             f"one of: {names} (or null with a measured sensor.calibration: "
                                             f"'tkc calibrate')")]
    model = pydantic.create_model(
        "SensorGeometry", __config__=pydantic.ConfigDict(extra="forbid", arbitrary_types_allowed=True),
        f_profile=(pyd_type(profile), pydantic.Field(default=declared, alias="profile")),
        f_calibration=(Optional[_CALIBRATION], pydantic.Field(default=None, alias="calibration")))
    model.__tkc_hints__ = {"profile": (profile, None),  # type: ignore[attr-defined]
                           "calibration": (Optional[SensorCalibration], None)}
    return Annotated[model, AfterValidator(functools.partial(_merged, sensor))], Node("sensor", "sensor", model)


def geometry_keys(node: Mapping[str, Any]) -> dict[str, Any]:
    """The geometry keys a ``sensor`` node states (``profile``, ``calibration``)."""
    return {k: node[k] for k in ("profile", "calibration") if k in node}


def sensor_geometry(node: Mapping[str, Any]) -> SensorCalibration:
    """The calibration of a ``sensor`` config node (``name``, ``profile``, ``calibration``): the node's
    profile (else the plugin's declared one) with ``calibration`` over it, checked by the schema
    :func:`tkc.settings.validate` uses (:func:`geometry_schema`).

    Raises:
        ConfigError: a bad value (key, value, what is allowed), or a sensor that declares no
            geometry (no profile, no ``sensor.calibration`` mm_per_px and image_size).
    """
    name = str(node.get("name", ""))
    typ, label = geometry_schema(name or None, declared_profile(name) if name else DEFAULT)
    try:
        return pydantic.TypeAdapter(typ).validate_python(geometry_keys(node))
    except pydantic.ValidationError as e:
        raise config_error(e, label) from None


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
