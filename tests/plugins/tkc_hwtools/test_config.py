"""tkc demo / calibrate / record compose their config like tkc run: the same typed schema."""
from __future__ import annotations

import pytest

from tkc.errors import ConfigError
from tkc.testing import assert_says
from tkc_hwtools.config import compose_config


def test_a_bad_value_is_one_sentence_naming_the_key():
    with pytest.raises(ConfigError) as e:
        compose_config(["robot=franka", "robot.release_margin_mm=-1"])
    assert_says(e, key="robot.release_margin_mm", value=-1, allowed=">= 0")


def test_a_good_config_composes():
    assert compose_config(["task=block"])["task"]["name"] == "block"
