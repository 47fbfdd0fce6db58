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


def _to_rosbags(ts, msg, msgtype: str):
    """rclpy message -> rosbags message object of ``msgtype`` (recursive, by field)."""
    import numpy as np
    cls = ts.types[msgtype]
    fields = ts.fielddefs[msgtype][1]
    kwargs = {}
    for fname, fdesc in fields:
        v = getattr(msg, fname)
        kind = fdesc[0]
        if kind == 2:                         # nested message (Nodetype.NAME)
            kwargs[fname] = _to_rosbags(ts, v, fdesc[1])
        elif kind in (3, 4):                  # array / sequence
            sub = fdesc[1][0]
            if sub[0] == 2:
                kwargs[fname] = [_to_rosbags(ts, x, sub[1]) for x in v]
            elif sub[1][0] in ("string", "wstring"):
                kwargs[fname] = list(v)
            else:
                dtype = {"float64": np.float64, "float32": np.float32, "bool": np.bool_,
                         "uint8": np.uint8, "int8": np.int8, "int32": np.int32, "uint32": np.uint32,
                         "int64": np.int64, "uint64": np.uint64, "int16": np.int16, "uint16": np.uint16,
                         "octet": np.uint8, "byte": np.uint8, "char": np.uint8}[sub[1][0]]
                if sub[1][0] in ("byte", "octet") and len(v) and isinstance(v[0], bytes):
                    v = b"".join(v)                        # (byte[]: rclpy gives 1-byte bytes)
                kwargs[fname] = np.frombuffer(v, np.uint8).copy() if isinstance(v, bytes) \
                    else np.asarray(v, dtype=dtype)
        elif isinstance(v, bytes):            # a ROS byte: rclpy gives b'\x01', rosbags an int
            kwargs[fname] = v[0]
        else:
            kwargs[fname] = v
    return cls(**kwargs)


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
        """Serialize a ROS message object and write it.

        The CDR is made by rosbags' serializer from a generic conversion of the message:
        rclpy's ``serialize_message`` pads an empty float64 sequence followed by an
        8-byte-aligned field differently from what the DDS path puts on the wire (and
        leaves the padding uninitialised), which strict readers reject."""
        conn = self._conns.get(name) or self.add_topic(name)
        obj = _to_rosbags(self._ts, msg, conn.msgtype)
        self._w.write(conn, int(t_ns), self._ts.serialize_cdr(obj, conn.msgtype))
        self.counts[name] += 1

    def close_chunk(self) -> None:
        """Close the open chunk now (written and flushed): bounds what a SIGKILL loses."""
        st = self._w.storage
        if not self.closed and st.chunk.bio.tell():
            st.close_chunk()

    def close(self) -> None:
        if not self.closed:
            self._w.close()
            self.closed = True

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
