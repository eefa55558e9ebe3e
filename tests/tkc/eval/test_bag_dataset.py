"""tkc.eval.bag_dataset: the offsets CSV of ``tkc dataset --bag`` and its one-sentence errors
(the bag side, which needs rosbags, is tests/plugins/tkc_ros/test_bag_dataset.py)."""
from __future__ import annotations

import pytest

from tkc.errors import InputError
from tkc.testing import assert_says
from tkc.eval.bag_dataset import bag_dataset, read_offsets
from tkc.types import Pose2D


def _csv(tmp_path, text):
    p = tmp_path / "offsets.csv"
    p.write_text(text)
    return p


def test_rows_without_an_index_are_in_recording_order(tmp_path):
    rows = read_offsets(_csv(tmp_path, "x_mm,z_mm,theta_deg\n1.5,-2,0\n0,0.25,3\n"))
    assert rows == [(None, Pose2D(1.5, -2.0, 0.0)), (None, Pose2D(0.0, 0.25, 3.0))]


def test_an_index_column_names_each_rows_image(tmp_path):
    rows = read_offsets(_csv(tmp_path, "index,theta_deg,z_mm,x_mm\n4,0,1,2\n0, 1 ,0,0\n"))
    assert rows == [(4, Pose2D(2.0, 1.0, 0.0)), (0, Pose2D(0.0, 0.0, 1.0))]


def test_a_missing_file_says_what_to_give(tmp_path):
    with pytest.raises(InputError) as e:
        read_offsets(tmp_path / "nope.csv")
    assert_says(e, source=str(tmp_path / "nope.csv"), says=["offsets CSV", "does not exist",
                                                            "give a CSV with columns x_mm,z_mm,theta_deg"])


def test_missing_columns_are_named(tmp_path):
    with pytest.raises(InputError) as e:
        read_offsets(p := _csv(tmp_path, "x_mm\n1\n"))
    assert_says(e, source=str(p), says=["lacks column(s) z_mm, theta_deg", "its columns must be"])


def test_no_rows_is_one_sentence(tmp_path):
    with pytest.raises(InputError) as e:
        read_offsets(p := _csv(tmp_path, "x_mm,z_mm,theta_deg\n"))
    assert_says(e, source=str(p), says="has no rows")


@pytest.mark.parametrize("text, message", [
    ("x_mm,z_mm,theta_deg\n1,2,3\nabc,0,0\n", "line 3: column 'x_mm' holds 'abc'; expected a finite number"),
    ("x_mm,z_mm,theta_deg\n1,,3\n", "line 2: column 'z_mm' holds ''; expected a finite number"),
    ("x_mm,z_mm,theta_deg\n1,2,inf\n", "line 2: column 'theta_deg' holds 'inf'; expected a finite number"),
    ("index,x_mm,z_mm,theta_deg\n-1,0,0,0\n", "line 2: column 'index' holds '-1'; expected a message index >= 0"),
    ("index,x_mm,z_mm,theta_deg\n1.5,0,0,0\n", "line 2: column 'index' holds '1.5'; expected a message index >= 0"),
    ("index,x_mm,z_mm,theta_deg\nfirst,0,0,0\n", "line 2: column 'index' holds 'first'; expected a message index"),
])
def test_a_malformed_row_names_its_line_and_column(tmp_path, text, message):
    with pytest.raises(InputError) as e:
        read_offsets(p := _csv(tmp_path, text))
    assert_says(e, source=str(p), says=message)


def test_a_binary_file_is_not_a_readable_csv(tmp_path):
    p = tmp_path / "offsets.csv"
    p.write_bytes(b"\xff\xfe\x00\x81" * 10)
    with pytest.raises(InputError) as e:
        read_offsets(p)
    assert_says(e, source=str(p), says="is not a readable CSV file")


def test_the_offsets_are_checked_before_the_demo_and_the_bag(tmp_path):
    with pytest.raises(InputError) as e:
        bag_dataset(tmp_path / "out", tmp_path / "bag.mcap", tmp_path / "missing.csv", tmp_path / "demo")
    assert_says(e, source=str(tmp_path / "missing.csv"), says=["offsets CSV", "does not exist"])
    assert not (tmp_path / "out").exists()
