import json

import numpy as np
import pytest

from tkc.demo import Demonstration, read_image
from tkc.errors import InputError
from tkc.eval.dataset import COLUMNS, DatasetWriter, read_dataset, write_dataset
from tkc.types import Pose2D
from tkc.testing import assert_says


def _demo(seed=0, shape=(240, 320, 3)):
    img = np.random.default_rng(seed).integers(0, 255, shape, dtype=np.uint8)
    return Demonstration(img, np.array([[10.0, 20.0], [200.0, 100.0]]), 25.0, task="gear", source="sim")


def test_round_trip(tmp_path):
    demo = _demo()
    images = [np.full((240, 320, 3), i * 40, np.uint8) for i in range(3)]
    offsets = [Pose2D(1.25, -2.5, 0.0), Pose2D(-4.0, 4.5, 1.5), Pose2D(0.0, 0.0, -3.0)]
    write_dataset(tmp_path / "ds", demo, images, offsets, source="robot", extra={"notes": "bench"})
    ds = read_dataset(tmp_path / "ds")
    assert len(ds) == 3 and ds.task == "gear"
    assert ds.meta["format"] == "tkc-dataset" and ds.meta["version"] == 1 and ds.meta["source"] == "robot"
    assert ds.meta["notes"] == "bench" and "created" in ds.meta
    assert [t.image for t in ds.trials] == ["images/000000.png", "images/000001.png", "images/000002.png"]
    assert ds.truth() == pytest.approx(np.array([[1.25, -2.5, 0.0], [-4.0, 4.5, 1.5], [0.0, 0.0, -3.0]]))
    assert ds.trials[1].offset == Pose2D(-4.0, 4.5, 1.5)
    for i in range(3):
        assert np.array_equal(ds.image(i), images[i])
    assert np.array_equal(ds.demo.image, demo.image)
    assert ds.demo.keypoints_uv == pytest.approx(demo.keypoints_uv)
    assert (tmp_path / "ds" / "trials.csv").read_text().splitlines()[0] == ",".join(COLUMNS)
    assert ds.fingerprint() == read_dataset(tmp_path / "ds").fingerprint()


def test_writer_flushes_each_trial(tmp_path):
    w = DatasetWriter(tmp_path / "ds", _demo(), source="robot")
    w.add(np.zeros((240, 320, 3), np.uint8), Pose2D(1, 2, 3))
    w.add(np.ones((240, 320, 3), np.uint8), Pose2D(4, 5, 6))
    ds = read_dataset(tmp_path / "ds")  # not closed yet: a stopped recording is still a dataset
    assert len(ds) == 2 and ds.trials[1].offset == Pose2D(4, 5, 6)
    w.close()


def test_writer_refuses_bad_input(tmp_path):
    with pytest.raises(InputError) as e:
        DatasetWriter(tmp_path / "a", _demo(), source="camera")
    assert_says(e, key="source", value="camera")
    with DatasetWriter(tmp_path / "b", _demo()) as w:
        with pytest.raises(InputError) as e:
            w.add(np.zeros((10, 10, 3), np.uint8), Pose2D())
        assert_says(e, says=["differs", "10x10x3", "240x320x3"])
    with pytest.raises(InputError) as e:
        DatasetWriter(tmp_path / "b", _demo())
    assert_says(e, value=str(tmp_path / "b"), says="already holds a dataset")
    with DatasetWriter(tmp_path / "b", _demo(), overwrite=True) as w:
        w.add(np.zeros((240, 320, 3), np.uint8), Pose2D())
    assert len(read_dataset(tmp_path / "b")) == 1
    (tmp_path / "c").mkdir()
    (tmp_path / "c" / "x.txt").write_text("x")
    with pytest.raises(InputError) as e:
        DatasetWriter(tmp_path / "c", _demo())
    assert_says(e, value=str(tmp_path / "c"), says="not empty")


def _valid(tmp_path):
    return write_dataset(tmp_path / "ds", _demo(), [np.zeros((240, 320, 3), np.uint8)], [Pose2D(1, 1, 0)])


@pytest.mark.parametrize("damage, message", [
    (lambda r: (r / "dataset.json").unlink(), "no dataset"),
    (lambda r: (r / "dataset.json").write_text("{"), "not valid JSON"),
    (lambda r: (r / "dataset.json").write_text(json.dumps({"format": "other", "version": 1})), "not a tkc dataset"),
    (lambda r: (r / "dataset.json").write_text(json.dumps({"format": "tkc-dataset", "version": 9})), "newer"),
    (lambda r: (r / "trials.csv").unlink(), "no trials.csv"),
    (lambda r: (r / "trials.csv").write_text("trial,image,x_mm\n0,images/000000.png,1\n"), "lacks column"),
    (lambda r: (r / "trials.csv").write_text("trial,image,x_mm,z_mm,theta_deg\n0,images/000000.png,abc,1,0\n"), "column 'x_mm' holds 'abc'"),
    (lambda r: (r / "trials.csv").write_text("trial,image,x_mm,z_mm,theta_deg\n0,images/000000.png,nan,1,0\n"), "expected a finite number"),
    (lambda r: (r / "images" / "000000.png").unlink(), "does not exist"),
    (lambda r: (r / "trials.csv").write_text("trial,image,x_mm,z_mm,theta_deg\n0,images/000000.png,1,1,0\n"
                                             "0,images/000000.png,1,1,0\n"), "repeats"),
    (lambda r: (r / "demo" / "demo.json").unlink(), "no demonstration"),
])
def test_read_rejects_damaged_datasets(tmp_path, damage, message):
    root = _valid(tmp_path)
    damage(root)
    with pytest.raises(InputError) as e:
        read_dataset(root)
    assert_says(e, says=[message, str(root)])  # what is wrong, and in which dataset


def test_image_of_another_size_is_reported(tmp_path):
    root = _valid(tmp_path)
    from tkc.demo import write_image

    write_image(root / "images" / "000000.png", np.zeros((120, 160, 3), np.uint8))
    ds = read_dataset(root)
    with pytest.raises(InputError) as e:
        ds.image(0)
    assert_says(e, says=["same sensor settings", "000000.png", "120x160x3"])
    assert read_image(root / "demo" / "goal.png").shape == (240, 320, 3)
