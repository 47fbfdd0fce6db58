"""recorder node: raw (serialized) subscriptions to every topic of the suite, written as
a rosbag2 directory with MCAP storage (spacebot.bag.writer).

Log time is the header stamp of each message (every recorded type starts with a
std_msgs/Header or, for /clock, a builtin_interfaces/Time: bytes 4-12 of the CDR), i.e.
the graph clock of the tick it belongs to. Each topic is subscribed with the QoS its
publisher offers (best effort for sensor streams), and the per-topic counts are logged
at the end. On SIGINT/SIGTERM the bag is closed properly. After SIGKILL the MCAP file
has no summary and there is no metadata.yaml; ``spacebot recover BAG`` rebuilds a
complete bag from every chunk closed before the kill -- chunks close at ~1 MiB of
messages or every ``chunk_period`` seconds, so at most the last ``chunk_period`` is lost.

Parameters: ``bag`` (output directory), ``metadata_file`` (JSON object for custom_data),
``chunk_period`` (wall seconds between forced chunk closes, default 1.0; 0: size only).
"""
from __future__ import annotations

import copy
import json
import struct
import sys

from rclpy.clock import Clock, ClockType

from ..bag.writer import BagWriter
from ..topics import TOPICS
from .common import SpacebotNode, msg_class, qos_for, run


def stamp_ns(raw: bytes) -> int:
    """Header stamp of a CDR-serialized message whose first field is a Time."""
    sec, nsec = struct.unpack_from("<iI", raw, 4)
    return sec * 1_000_000_000 + nsec


class RecorderNode(SpacebotNode):
    def __init__(self):
        super().__init__("recorder")
        self._last: dict[str, int] = {}
        self.duplicates = 0
        meta_file = self.param("metadata_file", "")
        meta = json.loads(open(meta_file).read()) if meta_file else {}
        self.writer = BagWriter(self.param("bag", "bag"), meta)
        self._subs = []
        for t in TOPICS:
            self.writer.add_topic(t.name, t.type, t.qos)
            qos = copy.copy(qos_for(t.name))
            qos.depth = max(qos.depth, 100)        # room for the polls (poll_period)
            self._subs.append((t.name, self.create_subscription(
                msg_class(t.type), t.name, lambda raw, name=t.name: self._on(name, raw), qos, raw=True)))
        # a chunk closes at ~1 MiB of messages or after chunk_period wall seconds,
        # whichever comes first: after SIGKILL at most the last chunk_period is lost
        period = float(self.param("chunk_period", 1.0))
        if period > 0:
            self.create_timer(period, self.writer.close_chunk,
                              clock=Clock(clock_type=ClockType.STEADY_TIME))
        # spin_loop in batches: every poll_period (5 ms) take every queued message of every
        # ready topic and run the due timers. Woken for each message, as the other nodes
        # are, the recorder would pay one wake (~0.1 ms of CPU) per message; a 5 ms poll
        # takes ~20 messages per wake. Every subscription queues at least 100 messages,
        # 0.5 s at 200 Hz, before one could be lost.
        self.poll_period = float(self.param("poll_period", 0.005))
        self.stop_linger = 0.0       # (stopped last: nobody waits for its messages)
        self.get_logger().info(f"recording {len(TOPICS)} topics to {self.writer.path}")
        # every stream's publisher matched in DDS, from this side (the publishers wait for
        # the recorder from theirs when launched with recording:=true)
        chain = [sub for name, sub in self._subs
                 if name not in ("/diagnostics", "/observer/alarm", "/control/mode")]
        self.ready_check = lambda: all(sub.get_publisher_count() >= 1 for sub in chain)

    def _on(self, name: str, raw: bytes) -> None:
        t = stamp_ns(raw)
        if t <= self._last.get(name, -1) and name not in ("/diagnostics",):
            self.duplicates += 1          # a lock-step re-send: already recorded
            return
        self._last[name] = t
        self.writer.write_raw(name, t, raw)

    def extra_stats(self) -> dict:
        """For the launcher's published-vs-recorded check: what the bag holds per topic,
        and the lock-step re-sends dropped as duplicates."""
        return {"recorded": dict(self.writer.counts), "duplicates": self.duplicates}

    def destroy_node(self):
        if not self.writer.closed:
            self.writer.close()
            counts = ", ".join(f"{k} {v}" for k, v in self.writer.counts.items() if v)
            print(f"[recorder] bag closed: {self.writer.path} ({counts})", file=sys.stderr)
        super().destroy_node()


def main(args=None):
    sys.exit(run(RecorderNode, args))
