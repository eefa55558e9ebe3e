"""tkc.rosbag: the one install sentence when rosbags is missing, and the shared typestore."""
from __future__ import annotations

import sys

import pytest

from tkc import rosbag
from tkc.errors import ConfigError


def test_without_rosbags_the_error_names_the_extra(monkeypatch):
    monkeypatch.setitem(sys.modules, "rosbags", None)  # what an environment without the package imports
    with pytest.raises(ConfigError) as e:
        rosbag.require_rosbags()
    assert str(e.value) == rosbag.INSTALL
    assert "pip install rosbags" in str(e.value) and "pip install '.[ros]'" in str(e.value)


def test_the_typestore_knows_the_image_message_and_is_shared():
    pytest.importorskip("rosbags", reason="needs rosbags: pip install '.[ros]'")
    ts = rosbag.typestore()
    assert rosbag.IMAGE in ts.types
    assert rosbag.typestore() is ts
    msg = ts.types[rosbag.IMAGE]
    assert [f for f in ("height", "width", "encoding", "data") if f in msg.__dataclass_fields__] == [
        "height", "width", "encoding", "data"]
