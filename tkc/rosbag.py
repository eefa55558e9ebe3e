"""Access to the ``rosbags`` library (tkc's ``ros`` extra), shared by the bag reader
(``tkc_gelsight.bag``) and the bag recorder (``tkc_ros``): one install sentence, one typestore."""
from __future__ import annotations

from functools import lru_cache
from typing import Any

from tkc.errors import ConfigError

INSTALL = "ROS 2 bags need the rosbags library, which is not installed: pip install rosbags (tkc's \"ros\" extra: pip install '.[ros]')"
IMAGE = "sensor_msgs/msg/Image"


def require_rosbags() -> None:
    """A ConfigError naming the extra to install when ``rosbags`` is missing."""
    try:
        import rosbags  # noqa: F401
    except ImportError:
        raise ConfigError(INSTALL) from None


@lru_cache(maxsize=1)
def typestore() -> Any:
    """ROS 2 Humble's message definitions (the CDR layout of the types tkc uses is the same in
    Humble, Iron and Jazzy; a bag's own embedded definitions are read first where it has them)."""
    require_rosbags()
    from rosbags.typesys import Stores, get_typestore

    return get_typestore(Stores.ROS2_HUMBLE)
