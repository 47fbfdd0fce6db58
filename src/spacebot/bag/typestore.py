"""A rosbags typestore that knows ROS 2 Jazzy's standard messages and spacebot_msgs."""
from __future__ import annotations

import sys
from functools import lru_cache
from pathlib import Path

from rosbags.typesys import Stores, get_types_from_msg, get_typestore

_REPO_MSGS = Path(__file__).resolve().parents[3] / "msg_defs" / "spacebot_msgs" / "msg"


def msg_dir() -> Path:
    """The installed spacebot_msgs/msg directory (the repo's msg_defs as fallback)."""
    installed = Path(sys.prefix) / "share" / "spacebot_msgs" / "msg"
    return installed if installed.is_dir() else _REPO_MSGS


@lru_cache(maxsize=1)
def typestore():
    ts = get_typestore(Stores.ROS2_JAZZY)
    types = {}
    for f in sorted(msg_dir().glob("*.msg")):
        types.update(get_types_from_msg(f.read_text(), f"spacebot_msgs/msg/{f.stem}"))
    ts.register(types)
    return ts
