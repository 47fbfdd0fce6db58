"""Reading rosbag2/MCAP bags with rosbags' AnyReader into numpy time series."""
from __future__ import annotations

from pathlib import Path

from rosbags.highlevel import AnyReader

from .typestore import typestore


def bag_path(bag: str | Path) -> Path:
    """``bag`` as a Path, or a one-line FileNotFoundError if it is not a finished bag."""
    bag = Path(bag)
    if not bag.exists():
        raise FileNotFoundError(f"{bag}: no such bag")
    if bag.is_dir() and not (bag / "metadata.yaml").exists():
        hint = " (its recorder did not finish it: `spacebot recover` rebuilds it)" if any(bag.glob("*.mcap")) else ""
        raise FileNotFoundError(f"{bag}: not a rosbag2 directory, no metadata.yaml{hint}")
    if bag.is_file() and bag.suffix not in (".mcap", ".db3", ".bag"):
        raise FileNotFoundError(f"{bag}: not a bag (a rosbag2 directory, or one .mcap, .db3 or .bag file)")
    return bag


def read_messages(bag: str | Path, topics=None):
    """Yield (topic, t_ns, message) in log-time order; messages are rosbags objects."""
    bag = bag_path(bag)
    with AnyReader([bag], default_typestore=typestore()) as reader:
        conns = [c for c in reader.connections if topics is None or c.topic in topics]
        if not conns:         # (none of the topics in the bag: rosbags reads every topic for no connection)
            return
        for conn, t_ns, raw in reader.messages(connections=conns):
            yield conn.topic, t_ns, reader.deserialize(raw, conn.msgtype)


def topic_counts(bag: str | Path) -> dict[str, int]:
    with AnyReader([bag_path(bag)], default_typestore=typestore()) as reader:
        out: dict[str, int] = {}
        for c in reader.connections:
            out[c.topic] = out.get(c.topic, 0) + c.msgcount
        return out


def custom_data(bag: str | Path) -> dict:
    import yaml
    meta = yaml.safe_load((bag_path(bag) / "metadata.yaml").read_text())
    return meta["rosbag2_bagfile_information"].get("custom_data") or {}
