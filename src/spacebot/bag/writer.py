"""BagWriter: a rosbag2 directory with MCAP storage, written with rosbags.

Message definitions are embedded (MCAP schemas), the offered QoS profile of every topic
is recorded (metadata.yaml and MCAP channel metadata), chunks are zstd-compressed and
about 1 MiB each. The log time of every message is its simulated time (graph clock).
Chunks are flushed to disk as they close, so after a crash everything up to the last
closed chunk (at most ~1 MiB of uncompressed messages) is readable.
"""
from __future__ import annotations

import json
from pathlib import Path

from rosbags.interfaces import Qos, QosDurability, QosHistory, QosLiveliness, QosReliability, QosTime
from rosbags.rosbag2 import CompressionFormat, CompressionMode, StoragePlugin, Writer

from ..topics import BY_NAME
from .typestore import typestore

_ZERO = QosTime(0, 0)
_INF = QosTime(9223372036, 854775807)


def qos_profile(qos_class: str) -> Qos:
    """The offered QoS of a topics.py QoS class, as rosbags records it."""
    rel = QosReliability.BEST_EFFORT if qos_class == "sensor" else QosReliability.RELIABLE
    dur = QosDurability.TRANSIENT_LOCAL if qos_class == "latched" else QosDurability.VOLATILE
    depth = {"sensor": 10, "latched": 1}.get(qos_class, 100)
    return Qos(QosHistory.KEEP_LAST, depth, rel, dur, _INF, _INF, QosLiveliness.AUTOMATIC, _INF,
               False)


class _FlushingMcap:
    """Wrap rosbags' McapWriter.close_chunk so each finished chunk reaches the disk."""

    @staticmethod
    def install(writer: Writer) -> None:
        storage = writer.storage
        original = storage.close_chunk

        def close_chunk():
            original()
            storage.bio.flush()

        storage.close_chunk = close_chunk


class BagWriter:
    """Write serialized messages to ``path`` (a new rosbag2 directory).

    Parameters
    ----------
    path : directory to create (must not exist).
    metadata : str -> str items stored in metadata.yaml ``custom_data`` (commit,
        scenario, seed, ...).
    """

    def __init__(self, path: str | Path, metadata: dict | None = None):
        self.path = Path(path)
        if self.path.exists():
            raise FileExistsError(f"{self.path}: bag directory already exists")
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._ts = typestore()
        self._w = Writer(self.path, version=9, storage_plugin=StoragePlugin.MCAP)
        self._w.set_compression(CompressionMode.STORAGE, CompressionFormat.ZSTD)
        for k, v in (metadata or {}).items():
            self._w.set_custom_data(str(k), v if isinstance(v, str) else json.dumps(v))
        self._w.open()
        _FlushingMcap.install(self._w)
        self._conns: dict[str, object] = {}
        self.counts: dict[str, int] = {}
        self.closed = False

    def add_topic(self, name: str, msgtype: str | None = None, qos_class: str | None = None):
        if name in self._conns:
            return self._conns[name]
        topic = BY_NAME.get(name)
        msgtype = msgtype or (topic.type if topic else None)
        if msgtype is None:
            raise KeyError(f"{name}: unknown topic (add it to spacebot/topics.py or give its type)")
        qos = qos_profile(qos_class or (topic.qos if topic else "reliable"))
        conn = self._w.add_connection(name, msgtype, typestore=self._ts, offered_qos_profiles=[qos])
        self._conns[name] = conn
        self.counts[name] = 0
        return conn

    def write_raw(self, name: str, t_ns: int, data: bytes) -> None:
        conn = self._conns.get(name) or self.add_topic(name)
        self._w.write(conn, int(t_ns), data)
        self.counts[name] += 1

    def write(self, name: str, t_ns: int, msg) -> None:
        """Serialize a ROS message (rclpy's C type support) and write it."""
        from rclpy.serialization import serialize_message
        self.write_raw(name, t_ns, serialize_message(msg))

    def close(self) -> None:
        if not self.closed:
            self._w.close()
            self.closed = True

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
