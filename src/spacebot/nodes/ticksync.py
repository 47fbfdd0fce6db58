"""TickSync: run a node's stage once per tick, when that tick's inputs have all arrived.

Messages are keyed by their header stamp (simulated time). An input is required at
tick k when its ``due(k)`` says so (slow sensors: only on their ticks). An input with
``offset=1`` counts for the tick after its stamp (the observer integrates the command
of the previous tick). If a required input of the oldest pending tick is still missing
``timeout`` wall seconds after the tick's other inputs arrived, the tick runs without
it and the miss is counted (a dropped sensor never stalls the graph). A tick whose
required input is still missing after the timeout while a later tick is complete is
skipped and counted (the message was lost, not late: only a free-running stream such as
``spacebot replay`` can run ahead of a node; in lock-step nothing does).

With ``--realtime`` an input with ``wait_in_realtime=False`` is never waited for: the
tick runs with it if it is already there, else without it, and one that comes after its
tick has run is dropped and counted as late (``misses``). The observer's command input is
one: waiting for the previous tick's command would chain every tick to the whole loop's
previous one, and once a node had skipped the tick after the last command no later tick
could ever be complete (the chain stopped).

Inputs are taken serialized (``raw=True``) and decoded by rosbags' CDR deserializer
(the typestore of bag/typestore.py, which knows spacebot_msgs): the messages are
rosbags dataclasses with the same field names, numpy arrays (read only) for numeric
sequences, and cost a third to a half of rclpy's conversion, which builds every nested
Python message twice (PointStamped 15 vs 5 us, Odometry 56 vs 19 us); over the chain
that is 12-28 % of the CPU of a lock-step tick. The two decode the DDS wire bytes of
every message a launch records to the same values (test/test_dds_suite.py). A message
rosbags refuses (more than 3 bytes of padding after its end, which other writers may
leave) is decoded by rclpy instead (counted: ``decode_fallbacks``); one neither decodes
is a ``bad_input`` diagnostic, not a dead node. ``SPACEBOT_TAKE=rclpy`` in the
environment takes rclpy messages throughout.
"""
from __future__ import annotations

import os
import time
from dataclasses import dataclass
from typing import Callable

from rclpy.clock import Clock, ClockType
from rclpy.qos import QoSProfile

from ..topics import BY_NAME
from .common import qos_for
from .convert import time_ns


REALTIME_QUEUE_DEPTH = 5      # [ticks] per input, --realtime only


def every_tick(k: int) -> bool:
    """``Input.due`` of an input every tick carries."""
    return True


@dataclass
class Input:
    topic: str
    msg_type: type
    due: Callable[[int], bool] = every_tick
    offset: int = 0
    optional_after_timeout: bool = False
    wait_in_realtime: bool = True


class TickSync:
    def __init__(self, node, tick_ns: int, inputs: list[Input], on_tick, timeout: float = 0.5,
                 raw_take: bool | None = None):
        """``raw_take``: take serialized messages and decode them with rosbags (module
        docstring); None: yes unless ``SPACEBOT_TAKE=rclpy`` is in the environment."""
        self.node = node
        self.tick_ns = tick_ns
        self.inputs = inputs
        self.on_tick = on_tick
        self.timeout = timeout
        self.next_k = 0
        self.buf: dict[int, dict[str, object]] = {}
        self.complete: set[int] = set()    # ticks of buf with every required input (kept as
        # messages arrive: scanning buf for them on every message was quadratic in a
        # --realtime node that falls behind, and made it fall further behind)
        self.first_seen: dict[int, float] = {}
        self.misses: dict[str, int] = {}
        self.stale = 0
        self.late = 0                  # ticks done more than one tick period after their first input
        self.max_latency = 0.0         # [s]
        self.done = 0
        self.decode_fallbacks = 0      # raw messages rosbags refused and rclpy decoded
        self._report_block = -1        # last block of report_every ticks reported on /diagnostics
        # lock-step: the input whose arrival completed the last tick (quiet_subscriptions)
        self._trigger: str | None = None
        self.lazy_wake = os.environ.get("SPACEBOT_WAKE", "trigger") != "every"
        self._last_republish = 0.0
        # the loop takes every message of a wake before the node runs a tick (flush): set
        # by common.spin_nodes under --realtime, so a node behind the plant sees all the
        # ticks that came and serves the newest (_drain); lock-step runs every tick anyway
        self.deferred = False
        self._dirty = False
        # messages no tick will serve, handed over as (topic, message): a late one of an
        # input not waited for, and those of a tick skipped (--realtime). The observer
        # takes its applied commands from them: a PWM period's thrust outlasts the tick
        # it came with, and one left out of the later ticks is an external force to it
        self.on_unserved: Callable[[str, object], None] | None = None
        # --realtime: the plant does not wait, so a node serves the newest complete tick
        # and skips older incomplete ones at once (counted) instead of waiting for them
        param = getattr(node, "param", lambda n, d: d)
        self.realtime = bool(param("realtime", False))
        # a tick's deadline: one tick period of wall time at the --realtime pace [s]
        self.deadline_s = tick_ns * 1e-9 / float(param("pace", 1.0))
        self._subs: dict = {}
        if raw_take is None:
            raw_take = os.environ.get("SPACEBOT_TAKE", "rosbags") != "rclpy"
        if raw_take:
            from ..bag.typestore import typestore
            store = typestore()
            self._deserialize = store.deserialize_cdr
        bus = getattr(node, "local_bus", None)
        for inp in inputs:
            if bus is not None and bus.is_local(inp.topic):
                # published in this process: the publisher's message object (LocalBus),
                # no DDS subscription (and nothing to match)
                bus.subscribe(inp.topic, node, lambda msg, inp=inp: self._on(inp, msg))
                continue
            q = qos_for(inp.topic)             # (a shared profile: copied, not changed)
            # lock-step: room for a burst while the stage runs; --realtime: a short queue
            # (REALTIME_QUEUE_DEPTH ticks), so a node that falls behind finds fresh samples
            # rather than a backlog the plant has long left behind
            depth = REALTIME_QUEUE_DEPTH if self.realtime else max(q.depth, 50)
            qos = QoSProfile(history=q.history, depth=depth, reliability=q.reliability,
                             durability=q.durability)
            if raw_take:
                type_name = BY_NAME[inp.topic].type
                # rosbags generates a type's decoder at its first use (~80 ms here): now,
                # before time starts, not at tick 0
                store.get_msgdef(type_name)
                cb = (lambda data, rx_ns=None, inp=inp, type_name=type_name: self._on_raw(inp, type_name, data, rx_ns))
            else:
                cb = (lambda msg, rx_ns=None, inp=inp: self._on(inp, msg, rx_ns))
            cb.takes_reception_time = True         # (common.drain passes it)
            self._subs[inp.topic] = node.create_subscription(inp.msg_type, inp.topic, cb, qos, raw=raw_take)
        # a steady (wall) clock: with use_sim_time a stalled graph would never time out
        node.create_timer(0.05, self._check_timeout, clock=Clock(clock_type=ClockType.STEADY_TIME))
        node.ready_check = self.matched

    def matched(self) -> bool:
        """Every input's subscription has matched a publisher in DDS (not only seen it in
        the graph), so the first tick's best-effort messages are not lost to a late match
        (the publishers check their side: SpacebotNode.unmatched_outputs)."""
        return not self.unmatched()

    def unmatched(self) -> list[str]:
        """Input topics whose subscription has matched no publisher yet."""
        return [t for t, sub in self._subs.items() if sub.get_publisher_count() < 1]

    def quiet_subscriptions(self) -> list:
        """The input subscriptions whose messages need not wake the node now: every input
        but the *trigger* (the one, carried every tick and waited for, whose arrival
        completed the last tick: the chain's order makes it the last again), as long as
        no buffered tick already holds a trigger message and waits for something else.
        The node's loop still takes every queued message of these at each wake (and the
        timeout timer wakes it at least every 50 ms), so a tick runs on the same messages;
        a node with k inputs wakes about once per tick instead of up to k times. A tick's
        latency (``late_ticks``, ``max_latency``) still counts from when DDS received its
        first input, not from the wake (``_on``'s ``rx_ns``). With ``--realtime`` a lost
        trigger message leaves its tick incomplete until the next trigger's wake, which
        skips it as a lost message would. Empty (wake on every input) before the first
        complete tick, or with ``SPACEBOT_WAKE=every`` in the environment."""
        if self._trigger is None or not self.lazy_wake:
            return []
        if any(self._trigger in have for have in self.buf.values()):
            return []
        return [sub for topic, sub in self._subs.items() if topic != self._trigger]

    def _on_raw(self, inp: Input, type_name: str, data: bytes, rx_ns: int | None = None) -> None:
        try:
            msg = self._deserialize(data, type_name)
        except Exception:                 # (rosbags.serde.SerdeError and what it wraps)
            # rosbags refuses more than 3 bytes after the message's end, which a writer
            # may leave as alignment padding (rclpy's serialize_message pads to 8): rclpy
            # decodes those; what neither decodes is a bad input
            from rclpy.serialization import deserialize_message
            try:
                msg = deserialize_message(data, inp.msg_type)
            except Exception as exc:
                self.node.fault("bad_input", f"{inp.topic}: cannot decode a {type_name}: {exc}")
                return
            self.decode_fallbacks += 1
        self._on(inp, msg, rx_ns)

    def _on(self, inp: Input, msg, rx_ns: int | None = None) -> None:
        """One input message; ``rx_ns``: when DDS received it (rmw ``received_timestamp``,
        system clock [ns]; None: now), what a tick's latency counts from."""
        k = int(round(time_ns(msg.header.stamp) / self.tick_ns)) + inp.offset
        if k < self.next_k:
            if not self._waits_for(inp):
                # its tick ran without it (the plant did not wait for it either)
                self.misses[inp.topic] = self.misses.get(inp.topic, 0) + 1
                self.node.fault("late_input", f"{inp.topic}: message for tick {k} came after the tick ran")
                if self.on_unserved is not None:
                    self.on_unserved(inp.topic, msg)
                return
            if k == self.next_k - 1:
                # a re-sent input of the tick just done: someone downstream lost our output
                now = time.monotonic()
                if now - self._last_republish > 0.2:
                    self._last_republish = now
                    self.node.republish()
                return
            self.stale += 1
            self.node.fault("stale_input", f"{inp.topic}: message for tick {k} after tick {self.next_k}")
            return
        self.buf.setdefault(k, {})[inp.topic] = msg
        if not self._missing(k):
            self.complete.add(k)
            if inp.due is every_tick and self._waits_for(inp):
                self._trigger = inp.topic
        if self._waits_for(inp) and k not in self.first_seen:     # (latency: from what the tick waits for)
            now = time.monotonic()
            self.first_seen[k] = now if rx_ns is None else now - max(0.0, (time.time_ns() - rx_ns) * 1e-9)
        if self.deferred:
            self._dirty = True            # (flush: once the wake's messages are all in)
        else:
            self._drain()

    def _missing(self, k: int) -> list[Input]:
        have = self.buf.get(k, {})
        return [i for i in self.inputs if i.due(k) and not (i.offset and k < i.offset)
                and self._waits_for(i) and i.topic not in have]

    def _waits_for(self, inp: Input) -> bool:
        """Whether a tick waits for this input (all do, but with --realtime those with
        ``wait_in_realtime=False``)."""
        return inp.wait_in_realtime or not self.realtime

    def _forget(self, k: int) -> dict:
        """Drop tick k from the buffers; returns its messages."""
        self.complete.discard(k)
        self.first_seen.pop(k, None)
        return self.buf.pop(k, {})

    def _skip_to_complete(self, newest: bool = False) -> bool:
        """Skip the pending incomplete ticks before the oldest complete later one
        (``newest``: every pending tick before the newest complete one)."""
        k = self.next_k
        later = [j for j in self.complete if j > k]
        if not later:
            return False
        j = max(later) if newest else min(later)
        for i in sorted(i for i in self.buf if i < j):
            msgs = self._forget(i)
            if self.on_unserved is not None:
                for topic, msg in msgs.items():
                    self.on_unserved(topic, msg)
        skipped = j - k
        self.misses["tick"] = self.misses.get("tick", 0) + skipped
        self.node.fault("dropped_tick", f"ticks {k}..{j - 1} skipped: a later tick was complete")
        self.next_k = j
        return True

    def flush(self) -> None:
        """Run what the messages taken since the last flush completed (``deferred``)."""
        if self._dirty:
            self._dirty = False
            self._drain()

    def _drain(self, force: bool = False) -> None:
        if self.realtime and self.deferred and len(self.complete) > 1:
            # behind the plant: serve the newest complete tick, skip the older ones (their
            # commands would come after the plant had moved on; serving them all in turn
            # only put the node further behind)
            self._skip_to_complete(newest=True)
        if self.realtime and self.next_k not in self.complete:
            missing = self._missing(self.next_k) if self.next_k in self.buf else None
            later_done = any(j > self.next_k for j in self.complete)
            if missing and later_done and all(i.optional_after_timeout for i in missing):
                force = True               # run it without its late slow sample
            else:
                self._skip_to_complete()
        while self.next_k in self.buf:
            k = self.next_k
            missing = self._missing(k)
            if missing:
                if not force or not all(i.optional_after_timeout for i in missing):
                    return
                for i in missing:
                    self.misses[i.topic] = self.misses.get(i.topic, 0) + 1
                    self.node.fault("dropout", f"{i.topic}: no message for tick {k}, running without")
            t_first = self.first_seen.get(k)
            msgs = self._forget(k)
            self.next_k += 1
            self.node.begin_tick()
            cpu = getattr(self.node, "cpu", None)
            c0 = cpu.begin() if cpu else 0.0
            try:
                self.on_tick(k, k * self.tick_ns, msgs)
            except ValueError as exc:
                # a message the node's conversions refuse (wrong length, non-finite, ...):
                # a diagnostic and no output this tick, never a dead node (nodes that
                # must answer every tick, the controller, catch it themselves)
                self.node.fault("bad_input", f"tick {k}: {exc}", k * self.tick_ns)
            if cpu:
                cpu.end(c0)
            self._account(k, t_first)
            force = False

    def _account(self, k: int, t_first: float | None) -> None:
        """Deadline bookkeeping: latency from the tick's first input to its output. In
        ``--realtime`` runs a tick later than one tick period is a deadline miss of this
        node; the figures go out on /diagnostics (lock-step runs have no deadline)."""
        self.done += 1
        if t_first is not None:
            lat = time.monotonic() - t_first
            self.max_latency = max(self.max_latency, lat)
            if lat > self.deadline_s:
                self.late += 1
        report = getattr(self.node, "report_every", 0)
        # once per block of `report` ticks, at the first tick done in it: in --realtime a
        # node skips ticks, and an exact k % report == 0 might never come (lock-step: the
        # same ticks as k % report == 0)
        if report and k // report != self._report_block:
            self._report_block = k // report
            self.node.publish_diagnostics(k * self.tick_ns, values={
                "tick": k, "ticks_done": self.done, "late_ticks": self.late,
                "dropped_ticks": self.misses.get("tick", 0), "max_latency_ms": round(1e3 * self.max_latency, 3),
                "decode_fallbacks": self.decode_fallbacks})

    def _check_timeout(self) -> None:
        k = self.next_k
        if k in self.first_seen and time.monotonic() - self.first_seen[k] > self.timeout:
            self._drain(force=True)
            # a later tick is complete, so this one's missing input is lost, not late
            # (a free-running stream such as a replay; in lock-step nothing runs ahead).
            # Skip it: the stage integrates the gap with the real elapsed time.
            if self.next_k == k and self._skip_to_complete():
                self._drain()
