"""tkc demo / calibrate / record compose their config like tkc run: the same typed schema."""
from __future__ import annotations

import pytest

from tkc.errors import ConfigError
from tkc_hwtools.config import compose_config


def test_a_bad_value_is_one_sentence_naming_the_key():
    with pytest.raises(ConfigError, match=r"^robot.release_margin_mm must be >= 0, got -1$"):
        compose_config(["robot=franka", "robot.release_margin_mm=-1"])


def test_a_good_config_composes():
    assert compose_config(["task=block"])["task"]["name"] == "block"
