from pathlib import Path

import pytest

from tkc.errors import ConfigError, HardwareError
from tkc_gelsight.discovery import find_device, find_devices
from tkc_gelsight.sensor import GelSightMini

from .conftest import fake_tree


def test_sysfs_picks_the_video_node_not_the_metadata_node(tmp_path):
    roots = fake_tree(
        tmp_path,
        {
            "video0": ("Integrated Camera: Integrated C", 0),
            "video1": ("Integrated Camera: Integrated C", 1),
            "video2": ("GelSight Mini R0B 28DJ-3ENE: Ge", 0),
            "video3": ("GelSight Mini R0B 28DJ-3ENE: Ge", 1),
        },
    )
    dev = find_device(**roots)
    assert dev.path == str(Path(roots["dev_root"]) / "video2")


def test_by_id_link_index0_only_and_resolved(tmp_path):
    roots = fake_tree(
        tmp_path,
        {"video4": ("UVC Camera", 0), "video5": ("UVC Camera", 1)},  # sysfs name without "GelSight"
        {
            "usb-GelSight_GelSight_Mini_R0B_2BKJ-7XP4_2BKJ7XP4-video-index0": "video4",
            "usb-GelSight_GelSight_Mini_R0B_2BKJ-7XP4_2BKJ7XP4-video-index1": "video5",
        },
    )
    devs = find_devices(**roots)
    assert [d.path for d in devs] == [str(Path(roots["dev_root"]) / "video4")]


def test_serial_chooses_among_two_sensors_and_ambiguity_is_a_config_error(tmp_path):
    roots = fake_tree(
        tmp_path,
        {
            "video0": ("GelSight Mini R0B 28DJ-3ENE: Ge", 0),
            "video1": ("GelSight Mini R0B 28DJ-3ENE: Ge", 1),
            "video2": ("GelSight Mini R0B 2BKJ-7XP4: Ge", 0),
            "video3": ("GelSight Mini R0B 2BKJ-7XP4: Ge", 1),
        },
    )
    assert find_device(serial="2BKJ7XP4", **roots).path.endswith("video2")
    assert find_device(serial="28dj-3ene", **roots).path.endswith("video0")
    with pytest.raises(ConfigError, match="2 cameras match.*sensor.serial"):
        find_device(**roots)


def test_no_sensor_is_a_hardware_error_listing_what_is_there(tmp_path):
    roots = fake_tree(tmp_path, {"video0": ("Integrated Camera", 0)})
    with pytest.raises(HardwareError, match="Integrated Camera.*sensor.device"):
        find_device(**roots)
    with pytest.raises(HardwareError, match="no camera named"):
        find_device(**{k: str(tmp_path / "missing") for k in roots})


def test_sensor_resolves_by_discovery_index_and_path(tmp_path):
    roots = fake_tree(tmp_path, {"video7": ("GelSight Mini R0B 28DJ-3ENE", 0)})
    assert GelSightMini(**roots).resolve() == str(Path(roots["dev_root"]) / "video7")
    assert GelSightMini(device=3, **roots).resolve() == 3
    assert GelSightMini(device="3", **roots).resolve() == 3
    with pytest.raises(HardwareError, match="does not exist"):
        GelSightMini(device=str(tmp_path / "nope"), **roots).resolve()
