"""Parametric objects and user height maps."""
from __future__ import annotations

import cv2
import numpy as np
import pytest
import torch

from tkc.errors import ConfigError
from tkc.geometry import SensorCalibration
from tkc.testing import assert_says
from tkc_sim.objects import OFF, build_object

FIELD_W, FIELD_H = SensorCalibration().field_mm  # 20.3 x 15.2 mm


def _grid(half_x: float, half_z: float, n: int = 401):
    x, z = torch.meshgrid(torch.linspace(-half_x, half_x, n), torch.linspace(-half_z, half_z, n), indexing="xy")
    return x.reshape(-1), z.reshape(-1)


@pytest.mark.parametrize("cfg", [
    {"kind": "gear"}, {"kind": "block"}, {"kind": "key"}, {"kind": "text"},
    {"kind": "gear", "teeth": 12, "module_mm": 2.0, "chamfer_mm": 0.0, "hole_radius_mm": 3.0},
    {"kind": "block", "width_mm": 25.0, "height_mm": 10.0, "corner_radius_mm": 1.0},
    {"kind": "key", "cut_depths_mm": [0.5, 1.0], "groove_depth_mm": 0.5},
    {"kind": "text", "text": "AB", "char_height_mm": 8.0},
])
def test_objects_are_larger_than_the_field_and_have_a_top_face(cfg):
    obj = build_object(cfg)
    x, z = _grid(FIELD_W / 2, FIELD_H / 2)
    h = obj.height_mm(x, z)
    assert h.max() == pytest.approx(0.0, abs=1e-4)  # the contact face
    assert (h <= 1e-6).all()
    big = obj.height_mm(*_grid(FIELD_W * 1.5, FIELD_H * 1.5))
    covered = (big > OFF / 2).float().reshape(401, 401)
    # parts of the object lie outside the field: it leaves the view as the offset grows
    xs = torch.linspace(-FIELD_W * 1.5, FIELD_W * 1.5, 401)
    zs = torch.linspace(-FIELD_H * 1.5, FIELD_H * 1.5, 401)
    cols, rows = covered.amax(0) > 0, covered.amax(1) > 0
    assert xs[cols].min() < -FIELD_W / 2 or xs[cols].max() > FIELD_W / 2 \
        or zs[rows].min() < -FIELD_H / 2 or zs[rows].max() > FIELD_H / 2
    assert hasattr(obj, "thickness_mm")


def test_gear_geometry_follows_its_parameters():
    g = build_object({"kind": "gear", "teeth": 20, "module_mm": 1.5, "center_mm": [0.0, -12.0], "tooth_phase_deg": 90.0})
    tip_r, root_r = 1.5 * 20 / 2 + 1.5, 1.5 * 20 / 2 - 1.25 * 1.5
    top = torch.tensor([-12.0 + tip_r - 0.4])  # on a tooth tip straight up
    assert g.height_mm(torch.tensor([0.0]), top) == pytest.approx(0.0, abs=1e-4)
    assert g.height_mm(torch.tensor([0.0]), torch.tensor([-12.0 + tip_r + 0.3])) == OFF
    # between two teeth (half a pitch away) just above the root circle: no material
    a = np.pi / 2 + np.pi / 20
    r = root_r + 1.0
    assert g.height_mm(torch.tensor([r * np.cos(a)]), torch.tensor([-12.0 + r * np.sin(a)])) == OFF
    assert g.height_mm(torch.tensor([0.0]), torch.tensor([-12.0])) == OFF  # the bore
    web = g.height_mm(torch.tensor([0.0]), torch.tensor([-12.0 + 8.5]))
    assert web == pytest.approx(-g.web_depth_mm, abs=1e-4)


def test_block_corners_and_edges():
    b = build_object({"kind": "block", "width_mm": 18.0, "height_mm": 30.0, "top_mm": 3.5, "chamfer_mm": 0.25})
    h = lambda x, z: float(b.height_mm(torch.tensor([x]), torch.tensor([z])))  # noqa: E731
    assert h(0.0, 0.0) == 0.0
    assert h(0.0, 3.5 - 0.1) == pytest.approx(-0.15, abs=1e-3)  # on the chamfer
    assert h(0.0, 3.6) == OFF and h(9.1, 0.0) == OFF and h(8.8, 3.3) < 0


def test_key_cuts_are_fine_features():
    k = build_object({"kind": "key"})
    x = torch.linspace(-12, 12, 2401)
    # the top edge z where the blade ends, per x: the cuts make it go up and down by their depths
    zs = torch.linspace(-1, 4, 501)
    X, Z = torch.meshgrid(x, zs, indexing="ij")
    inside = k.height_mm(X.reshape(-1), Z.reshape(-1)).reshape(X.shape) > OFF / 2
    top = torch.where(inside, Z, torch.full_like(Z, -9)).amax(1)
    assert top.max() == pytest.approx(k.top_mm, abs=0.02)
    assert top.min() == pytest.approx(k.top_mm - max(k.cut_depths_mm), abs=0.05)


def test_user_height_map_npy_and_png(tmp_path):
    arr = np.zeros((100, 200))
    arr[40:60, 150:170] = 0.4  # a raised square right of centre
    np.save(tmp_path / "m.npy", arr)
    obj = build_object({"kind": "heightmap", "path": str(tmp_path / "m.npy"), "mm_per_px": 0.1, "center_mm": [1.0, 2.0]})
    # map pixel (u=160, v=50) -> x = 1 + (160 - 99.5) * 0.1, z = 2 - (50 - 49.5) * 0.1
    assert float(obj.height_mm(torch.tensor([7.05]), torch.tensor([1.95]))) == pytest.approx(0.0, abs=1e-5)
    assert float(obj.height_mm(torch.tensor([1.0]), torch.tensor([2.0]))) == pytest.approx(-0.4, abs=1e-5)
    assert float(obj.height_mm(torch.tensor([30.0]), torch.tensor([2.0]))) == OFF
    img = (arr / 0.4 * 65535).astype(np.uint16)
    cv2.imwrite(str(tmp_path / "m.png"), img)
    png = build_object({"kind": "heightmap", "path": str(tmp_path / "m.png"), "mm_per_px": 0.1, "relief_mm": 0.4})
    assert float(png.height_mm(torch.tensor([6.05]), torch.tensor([-0.05]))) == pytest.approx(0.0, abs=1e-4)
    assert float(png.height_mm(torch.tensor([0.0]), torch.tensor([0.0]))) == pytest.approx(-0.4, abs=1e-4)


def test_bad_object_configs_are_config_errors(tmp_path):
    with pytest.raises(ConfigError, match="available"):
        build_object({"kind": "sphere"})
    with pytest.raises(ConfigError, match="teeth_count"):
        build_object({"kind": "gear", "teeth_count": 3})
    with pytest.raises(ConfigError, match="does not exist"):
        build_object({"kind": "heightmap", "path": str(tmp_path / "none.npy")})
    (tmp_path / "bad.png").write_bytes(b"not a png")
    with pytest.raises(ConfigError, match="readable"):
        build_object({"kind": "heightmap", "path": str(tmp_path / "bad.png")})
    np.save(tmp_path / "v.npy", np.zeros(5))
    with pytest.raises(ConfigError, match="2-D"):
        build_object({"kind": "heightmap", "path": str(tmp_path / "v.npy")})


def _checked(overrides):
    """``settings.validate`` of the composed overrides, naming sources as ``tkc run`` does."""
    from tkc_testing import compose

    from tkc import provenance, settings

    c = compose(overrides)
    return settings.validate(c, lambda k: provenance.find(k, overrides, {"task": c["task"]["name"]}, "config", []))


@pytest.mark.parametrize("override, message", [
    ("task.object.teeth=abc", "task.object.teeth must be an integer, got 'abc'"),
    ("+task.object.colour=1", "task.object has no option 'colour'; its options are: teeth, module_mm, "),
    ("task.object.kind=cube", "unknown simulated object kind 'cube'; available: bars, block, "),
])
def test_task_object_is_checked_in_the_configs_one_pass_naming_its_source(override, message):
    with pytest.raises(ConfigError) as e:
        _checked(["task=gear", override])
    assert str(e.value).startswith(message) and str(e.value).endswith(f"(from the override {override})")


def test_a_height_maps_scale_is_checked_before_the_map_is_read():
    with pytest.raises(ConfigError) as e:  # the path does not exist: the scale is refused first, in the pass
        _checked(["task=heightmap", "task.object.path=/nonexistent.png", "task.object.mm_per_px=-1"])
    assert_says(e, key="task.object.mm_per_px", value=-1, allowed="> 0", source="the override task.object.mm_per_px=-1")
    assert _checked(["task=gear"]).task.object["kind"] == "gear"  # a valid object passes as it is
