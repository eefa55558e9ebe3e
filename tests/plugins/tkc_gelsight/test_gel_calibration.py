"""sensor=gelsight_mini sensor.calibration_file=CALIB: checked when the sensor is built (before
anything connects), offered to the run for the gel's press depth, area and tilt."""
from __future__ import annotations

import pytest
from shape_testing import calibration

from tkc.cli import main as tkc_main
from tkc.errors import ConfigError, InputError
from tkc.geometry import SensorCalibration
from tkc.registry import BuildContext
from tkc.shape import SHARED_CALIBRATION
from tkc.shape.contact_stats import calibration_id
from tkc.testing import assert_says
from tkc_gelsight.sensor import Digit, GelSightMini


@pytest.fixture
def gel(tmp_path):
    return calibration().save(tmp_path / "gel.json")


def test_a_calibration_file_is_offered_to_the_run(gel):
    ctx = BuildContext(calibration=SensorCalibration())
    s = GelSightMini(device="/nonexistent", calibration_file=str(gel), context=ctx)
    assert not s.is_connected  # checked without connecting
    offered = ctx.shared[SHARED_CALIBRATION]()
    assert calibration_id(offered) == calibration_id(calibration()) and offered.source == str(gel)
    assert SHARED_CALIBRATION not in BuildContext().shared
    GelSightMini(device="/nonexistent", context=(plain := BuildContext()))  # no file: nothing offered
    assert SHARED_CALIBRATION not in plain.shared
    d = Digit(device="/nonexistent", calibration_file=str(gel), context=(dctx := BuildContext()))
    assert d.shape_calibration is not None and SHARED_CALIBRATION in dctx.shared


def test_a_missing_corrupt_or_mismatched_file_is_one_sentence(tmp_path, gel):
    with pytest.raises(InputError) as e:
        GelSightMini(device="/nonexistent", calibration_file=str(tmp_path / "nope.json"))
    assert_says(e, value=str(tmp_path / "nope.json"), says=["does not exist", "'tkc shape calibrate'"])
    bad = tmp_path / "bad.json"
    bad.write_text('{"format": "tkc-shape-calibration", "version": 1, "model": ')
    with pytest.raises(InputError, match="is not valid JSON"):
        GelSightMini(device="/nonexistent", calibration_file=str(bad))
    with pytest.raises(ConfigError) as e:
        GelSightMini(device="/nonexistent", calibration_file=str(gel), output_size=[480, 640])
    assert_says(e, key="sensor.output_size", says=["made on 240x320 images", "delivers 480x640"])
    ctx = BuildContext(calibration=SensorCalibration(mm_per_px=(0.04, 0.04)))
    with pytest.raises(ConfigError) as e:
        GelSightMini(device="/nonexistent", calibration_file=str(gel), context=ctx)
    assert_says(e, key="sensor.calibration.mm_per_px", says=["made at 0.0634 x 0.0634 mm per pixel", "is 0.04 x 0.04"])


def test_tkc_run_checks_the_file_before_anything_connects(tmp_path, capsys):
    rc = tkc_main(["run", "sensor=gelsight_mini", "sensor.device=/nonexistent",
                   f"sensor.calibration_file={tmp_path / 'nope.json'}", f"hydra.run.dir={tmp_path / 'run'}"])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2 and err[-1].startswith("tkc: error: calibration file ") and "does not exist" in err[-1], err
    assert not any("Traceback" in x for x in err)
