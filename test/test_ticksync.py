"""TickSync's tick bookkeeping without DDS: which ticks run, with which inputs, in
lock-step and in ``--realtime`` (a stand-in node records subscriptions and faults)."""
from __future__ import annotations

import time
from types import SimpleNamespace

import numpy as np
import pytest

from spacebot.nodes.common import TickCpu
from spacebot.nodes.ticksync import Input, TickSync
from spacebot.timing import ns_to_stamp

TICK_NS = 5_000_000


class FakeNode:
    """What TickSync uses of a SpacebotNode; messages are delivered by calling ``feed``."""

    def __init__(self, realtime: bool):
        self.realtime = realtime
        self.callbacks: dict[str, object] = {}
        self.faults: dict[str, int] = {}
        self.republished = 0
        self.report_every = 0

    def param(self, name, default):
        return self.realtime if name == "realtime" else default

    def create_subscription(self, msg_type, topic, cb, qos, raw=False):
        self.callbacks[topic] = cb
        return SimpleNamespace(topic=topic)

    def create_timer(self, *a, **k):
        return None

    def fault(self, key, message, t_ns=0):
        self.faults[key] = self.faults.get(key, 0) + 1

    def begin_tick(self):
        pass

    def republish(self):
        self.republished += 1

    def feed(self, topic: str, k: int, *rx_ns):
        """``rx_ns``: the reception time common.drain passes (system clock [ns])."""
        s, ns = ns_to_stamp(k * TICK_NS)
        self.callbacks[topic](SimpleNamespace(header=SimpleNamespace(stamp=SimpleNamespace(sec=s, nanosec=ns)),
                                              k=k), *rx_ns)


def _sync(realtime: bool, wait_in_realtime: bool):
    node = FakeNode(realtime)
    ran: list[tuple[int, int | None]] = []      # (tick, stamp tick of the command it got)
    sync = TickSync(node, TICK_NS, [Input("/sensors/joint_states", object),
                                    Input("/actuators/command", object, offset=1, wait_in_realtime=wait_in_realtime)],
                    lambda k, t_ns, m: ran.append((k, m["/actuators/command"].k if "/actuators/command" in m else None)),
                    raw_take=False)          # (feed hands over message objects)
    return node, sync, ran


def test_lockstep_waits_for_the_previous_command():
    node, sync, ran = _sync(realtime=False, wait_in_realtime=False)
    node.feed("/sensors/joint_states", 0)
    node.feed("/sensors/joint_states", 1)
    assert ran == [(0, None)]                  # tick 1 needs the command of tick 0
    node.feed("/actuators/command", 0)
    assert ran == [(0, None), (1, 0)]


def test_lockstep_wakes_on_the_trigger_input_only(monkeypatch):
    """quiet_subscriptions: after a tick completes on an every-tick input (the trigger),
    the other inputs need not wake the node, until a buffered tick holds a trigger message
    and waits for another input (then every input wakes it again); a slow input never
    becomes the trigger, nor one a ``--realtime`` tick does not wait for; with
    ``SPACEBOT_WAKE=every`` every input wakes the node."""
    def make(realtime=False):
        node = FakeNode(realtime)
        ran = []
        sync = TickSync(node, TICK_NS, [Input("/sensors/joint_states", object), Input("/sensors/vscmg", object),
                                        Input("/sensors/star_tracker", object, due=lambda k: k % 2 == 0)],
                        lambda k, t_ns, m: ran.append(k), raw_take=False)
        return node, sync, ran

    def quiet(sync):
        return sorted(sub.topic for sub in sync.quiet_subscriptions())
    node, sync, ran = make()
    assert quiet(sync) == []                       # no tick complete yet
    node.feed("/sensors/joint_states", 0), node.feed("/sensors/star_tracker", 0)
    assert quiet(sync) == []
    node.feed("/sensors/vscmg", 0)
    assert ran == [0] and quiet(sync) == ["/sensors/joint_states", "/sensors/star_tracker"]     # /b completed tick 0
    node.feed("/sensors/joint_states", 1)
    assert quiet(sync) == ["/sensors/joint_states", "/sensors/star_tracker"]          # tick 1 still waits for /b
    node.feed("/sensors/vscmg", 1)
    assert ran == [0, 1] and quiet(sync) == ["/sensors/joint_states", "/sensors/star_tracker"]
    node.feed("/sensors/vscmg", 2)                             # the trigger first: tick 2 waits for /a, /slow
    assert quiet(sync) == []
    node.feed("/sensors/joint_states", 2), node.feed("/sensors/star_tracker", 2)      # completed by the slow input: trigger kept
    assert ran == [0, 1, 2] and quiet(sync) == ["/sensors/joint_states", "/sensors/star_tracker"]
    node, sync, ran = make(realtime=True)
    for topic in ("/sensors/joint_states", "/sensors/star_tracker", "/sensors/vscmg"):
        node.feed(topic, 0)
    assert ran == [0] and quiet(sync) == ["/sensors/joint_states", "/sensors/star_tracker"]
    # --realtime: an input the tick does not wait for (the observer's command) never triggers
    node = FakeNode(True)
    sync = TickSync(node, TICK_NS, [Input("/sensors/joint_states", object),
                                    Input("/actuators/command", object, offset=1, wait_in_realtime=False)],
                    lambda k, t_ns, m: None, raw_take=False)
    node.feed("/sensors/joint_states", 0), node.feed("/sensors/joint_states", 1)
    assert quiet(sync) == ["/actuators/command"]
    node.feed("/actuators/command", 1), node.feed("/actuators/command", 2)    # (for ticks 2, 3)
    node.feed("/sensors/joint_states", 2)
    assert quiet(sync) == ["/actuators/command"]
    monkeypatch.setenv("SPACEBOT_WAKE", "every")
    node, sync, ran = make()
    for topic in ("/sensors/joint_states", "/sensors/star_tracker", "/sensors/vscmg"):
        node.feed(topic, 0)
    assert ran == [0] and quiet(sync) == []


def test_tick_latency_counts_from_the_first_inputs_reception():
    """A tick's latency starts when DDS received its first input (the reception time
    common.drain passes), not when the node took it: an input quiet for 0.3 s before the
    trigger woke the node makes a 0.3 s tick, late in --realtime (one tick period)."""
    import time
    node, sync, ran = _sync(realtime=True, wait_in_realtime=False)
    assert getattr(node.callbacks["/sensors/joint_states"], "takes_reception_time", False)
    node.feed("/sensors/joint_states", 0, time.time_ns() - 300_000_000)
    assert ran == [(0, None)] and 0.3 <= sync.max_latency < 1.0 and sync.late == 1
    node.feed("/sensors/joint_states", 1)            # (no reception time: now)
    assert sync.late == 1 and sync.done == 2


def test_realtime_observer_does_not_wait_for_the_chain():
    """The chain's cycle (observer tick k needs command k-1) is cut in --realtime: a tick
    runs on its sensors alone, a command that came first is used, a late one is counted
    and handed to ``on_unserved`` (no re-publish request: the observer still takes the
    thrust of its PWM period for the ticks to come), and nothing stalls."""
    node, sync, ran = _sync(realtime=True, wait_in_realtime=False)
    unserved = []
    sync.on_unserved = lambda topic, m: unserved.append((topic, m.k))
    for k in range(4):
        node.feed("/sensors/joint_states", k)
    assert ran == [(k, None) for k in range(4)]
    node.feed("/actuators/command", 0)                   # for tick 1, which ran without it
    assert sync.misses["/actuators/command"] == 1 and node.faults["late_input"] == 1
    assert node.republished == 0 and unserved == [("/actuators/command", 0)]
    node.feed("/actuators/command", 3)                   # in time for tick 4
    node.feed("/sensors/joint_states", 4)
    node.feed("/sensors/joint_states", 5)
    assert ran[4:] == [(4, 3), (5, None)]
    assert sync.done == 6 and sync.misses.get("tick", 0) == 0


def test_realtime_behind_serves_the_newest_complete_tick():
    """``--realtime`` with the loop's deferred ticks (common.spin_nodes): a node that finds
    three complete ticks after one wake (it fell behind the plant) serves only the
    newest and counts the two older as dropped; their commands would have come after
    the plant had moved on. Their messages go to ``on_unserved``, in tick order. Lock-step,
    and without deferral (a message at a time), every tick runs in order."""
    for realtime, deferred, expect in ((True, True, [2]), (True, False, [0, 1, 2]), (False, True, [0, 1, 2])):
        node = FakeNode(realtime)
        ran, unserved = [], []
        sync = TickSync(node, TICK_NS, [Input("/sensors/joint_states", object), Input("/sensors/vscmg", object)],
                        lambda k, t_ns, m: ran.append(k), raw_take=False)
        sync.on_unserved = lambda topic, m: unserved.append((m.k, topic))
        sync.deferred = deferred and realtime       # (what spin_nodes sets)
        for k in range(3):
            node.feed("/sensors/joint_states", k)
        for k in range(3):
            node.feed("/sensors/vscmg", k)
        sync.flush()
        assert ran == expect, (realtime, deferred, ran)
        assert sync.misses.get("tick", 0) == 3 - len(expect)
        assert sorted(unserved) == unserved == [(k, t) for k in range(3) if k not in expect
                                                for t in ("/sensors/joint_states", "/sensors/vscmg")]
        # and on from there, one tick per wake, none dropped
        node.feed("/sensors/joint_states", 3)
        node.feed("/sensors/vscmg", 3)
        sync.flush()
        assert ran[-1] == 3 and sync.misses.get("tick", 0) == 3 - len(expect)


def test_local_bus_hands_messages_between_nodes_of_one_process():
    """LocalBus (nodes/common.py): a topic whose publisher runs in the process goes to
    its subscribers there as the message object, queued and delivered a batch at a time
    (deliver_local), so a tick that publishes runs its consumer in the same pass without
    re-entering it; no DDS subscription is made for it. Topics published elsewhere, and a
    process of one node, stay on DDS."""
    from spacebot.nodes.common import LocalBus, deliver_local
    bus = LocalBus({"sensors", "attitude_filter"})
    assert bus.is_local("/sensors/imu") and not bus.is_local("/plant/accel") and not bus.is_local("/diagnostics")
    assert not LocalBus({"sensors"}).is_local("/sensors/imu")
    node = FakeNode(realtime=False)
    node.local_bus = bus
    ran = []
    sync = TickSync(node, TICK_NS, [Input("/sensors/imu", object), Input("/plant/accel", object)],
                    lambda k, t_ns, m: ran.append((k, m["/sensors/imu"].k)), raw_take=False)
    assert set(node.callbacks) == {"/plant/accel"}           # (DDS: only the other process's topic)
    for k in range(2):
        s, ns = ns_to_stamp(k * TICK_NS)
        bus.publish("/sensors/imu", SimpleNamespace(header=SimpleNamespace(stamp=SimpleNamespace(sec=s, nanosec=ns)),
                                                    k=k))
    assert len(bus.queue) == 2 and not ran                  # (queued, not run inside publish)
    node.feed("/plant/accel", 0)
    node.feed("/plant/accel", 1)
    deliver_local(bus, {id(node): 0}, [[]], [sync])
    assert ran == [(0, 0), (1, 1)] and not bus.queue


def test_realtime_waiting_for_the_command_stalls():
    """Why: with the command required, a realtime node that skipped ahead past the
    chain's last command can never complete a tick again (what the suite did before)."""
    node, sync, ran = _sync(realtime=True, wait_in_realtime=True)
    node.feed("/sensors/joint_states", 0)
    for k in range(1, 6):
        node.feed("/sensors/joint_states", k)
    assert ran == [(0, None)] and sync.next_k == 1


def test_a_refused_message_is_a_fault_not_a_dead_node():
    """A tick whose conversions raise ValueError (wrong length, non-finite) is counted
    as a bad_input fault, and the next tick runs as usual."""
    node = FakeNode(realtime=False)
    ran = []

    def on_tick(k, t_ns, m):
        if k == 1:
            raise ValueError("JointState.position: expected 7 values, got 6")
        ran.append(k)
    TickSync(node, TICK_NS, [Input("/sensors/joint_states", object)], on_tick, raw_take=False)
    for k in range(3):
        node.feed("/sensors/joint_states", k)
    assert ran == [0, 2] and node.faults == {"bad_input": 1}


def test_raw_take_decodes_with_rosbags_and_refuses_garbage():
    """The nodes' default take (``raw_take``): serialized bytes, decoded by rosbags, reach
    the tick with the values rclpy would give (stamp, names, numeric arrays, a NaN kept
    for the node's own checks); bytes with padding after the message's end (rclpy's
    serialize_message pads to 8, rosbags allows 3) are decoded by rclpy and counted;
    bytes that do not decode are a bad_input fault for that message, and the next tick
    runs."""
    from rclpy.serialization import serialize_message
    from sensor_msgs.msg import JointState
    node = FakeNode(realtime=False)
    got = []
    sync = TickSync(node, TICK_NS, [Input("/sensors/joint_states", JointState)],
                    lambda k, t_ns, m: got.append((k, m["/sensors/joint_states"])), raw_take=True)
    cb = node.callbacks["/sensors/joint_states"]

    def joint_state(k, effort):
        m = JointState()
        s, ns = ns_to_stamp(k * TICK_NS)
        m.header.stamp.sec, m.header.stamp.nanosec = s, ns
        m.name = [f"joint{i}" for i in range(1, 8)]
        m.position = [0.1 * i + k for i in range(7)]
        m.velocity, m.effort = [float("nan")] + [0.0] * 6, effort
        return m
    sent = joint_state(0, [1.5] * 7)             # (ends on a double: no padding after it)
    cb(serialize_message(sent))
    assert sync.decode_fallbacks == 0
    cb(b"\x00\x01\x00\x00\x07")                 # (a truncated message)
    cb(serialize_message(joint_state(1, [])))   # (ends on a sequence length: 4 bytes of padding)
    assert sync.decode_fallbacks == 1
    assert [k for k, _ in got] == [0, 1] and node.faults == {"bad_input": 1}
    m = got[0][1]
    assert (m.header.stamp.sec, m.header.stamp.nanosec) == (0, 0) and list(m.name) == list(sent.name)
    assert np.array_equal(m.position, np.asarray(sent.position)) and np.isnan(m.velocity[0])
    assert np.array_equal(m.effort, np.full(7, 1.5)) and len(got[1][1].effort) == 0


def _busy(cpu_s: float) -> None:
    """Spin until this thread has used ``cpu_s`` more CPU seconds."""
    end = time.thread_time() + cpu_s
    while time.thread_time() < end:
        pass


def test_cpu_per_tick_splits_core_tick_and_main_thread():
    """TickCpu puts each CPU interval where it belongs: the core's step in ``core``, the
    rest of a tick's handling in ``tick`` only, work between ticks (taking messages,
    waking) in ``main_thread`` only; one count per tick run. Per tick here: core 1.0 ms,
    0.5 ms more in the tick, 0.7 ms between ticks."""
    node = FakeNode(realtime=False)
    node.cpu = TickCpu()
    core = SimpleNamespace(step=lambda: _busy(1.0e-3))
    node.stage = core
    core.step = node.cpu.timed(core.step)

    def on_tick(k, t_ns, m):
        node.stage.step()
        _busy(0.5e-3)
    TickSync(node, TICK_NS, [Input("/sensors/joint_states", object)], on_tick, raw_take=False)
    n = 40
    for k in range(n):
        node.feed("/sensors/joint_states", k)
        if k < n - 1:
            _busy(0.7e-3)
    c = node.cpu.per_tick_ms()
    assert c["ticks"] == n
    assert 1.0 <= c["core"] < 1.15
    assert 0.5 <= c["tick"] - c["core"] < 0.65
    assert 0.7 * (n - 1) / n <= c["main_thread"] - c["tick"] < 0.7 + 0.15
    assert c["process"] >= c["main_thread"]
