"""Shared pieces of the thin nodes: QoS, parameters -> Config, diagnostics, main()."""
from __future__ import annotations

import collections
import contextlib
import gc
import json
import os
import signal
import sys
import threading
import time
from pathlib import Path

import rclpy
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.parameter import Parameter
from rclpy.event_handler import PublisherEventCallbacks, SubscriptionEventCallbacks
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.qos import (DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy,
                       qos_profile_sensor_data)

from ..config import Config, default_config_dir
from ..topics import BY_NAME, dds_consumers
from .convert import time_msg
from .dds_profiles import sender_thread_profile_for_realtime

LATCHED = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.TRANSIENT_LOCAL, history=HistoryPolicy.KEEP_LAST)
RELIABLE = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.VOLATILE, history=HistoryPolicy.KEEP_LAST)


def qos_for(topic: str) -> QoSProfile:
    """The QoS of a topic of spacebot/topics.py."""
    cls = BY_NAME[topic].qos
    return {"sensor": qos_profile_sensor_data, "latched": LATCHED, "reliable": RELIABLE}[cls]


@contextlib.contextmanager
def standalone_node(name: str):
    """An rclpy node for a command-line tool (``replay``, ``echo``, ``graph``), destroyed
    and the context shut down on the way out. Ctrl-C is KeyboardInterrupt (the CLI's exit
    130), also in a script's background job, where SIGINT comes ignored; no rclpy signal
    handlers (as in the nodes)."""
    from rclpy.signals import SignalHandlerOptions
    signal.signal(signal.SIGINT, signal.default_int_handler)
    rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
    node = rclpy.create_node(name)
    try:
        yield node
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


def msg_class(type_name: str):
    """The ROS message class of a "pkg/msg/Name" type string."""
    pkg, _, name = type_name.split("/")
    return getattr(__import__(f"{pkg}.msg", fromlist=[name]), name)


NULL_STRINGS = ("null", "~")        # a YAML null, as a ROS 2 parameter


def nested_parameters(node: Node) -> dict:
    """All parameters of ``node`` as a nested dict ("a.b.c" -> {"a": {"b": {"c": ..}}})."""
    out: dict = {}
    for name, param in node._parameters.items():
        if name in ("use_sim_time",) or name.startswith("qos_overrides"):
            continue
        parts = name.split(".")
        d = out
        for p in parts[:-1]:
            d = d.setdefault(p, {})
        value = param.value
        if hasattr(value, "tolist"):
            value = value.tolist()
        elif isinstance(value, (list, tuple)):
            value = list(value)
        elif value in NULL_STRINGS:
            # (ROS 2 parameters have no null: rcl's YAML parser passes a params file's
            # null on as this string; the file's own reading, yaml.safe_load, gives None)
            value = None
        d[parts[-1]] = value
    return out


class TickCpu:
    """Where a node's CPU goes per tick: ``core`` is its pure core's step (the same code
    `spacebot sim` runs), ``tick`` a tick's whole handling (converting the inputs, the
    core, converting and publishing the outputs), ``main_thread`` the main thread from
    the start of the first tick to the end of the last (``tick`` plus taking messages,
    waking, TickSync's bookkeeping, timers), ``process`` every thread of the process over
    the same window (plus the DDS threads). CPU time, not wall time: what a node costs
    whether or not it waited (``time.thread_time`` / ``time.process_time``; ~1 us per
    call). Written to the stats file (``SpacebotNode.write_stats``) and gathered by the
    launcher into ``launch.json``'s ``cpu_ms_per_tick``."""

    def __init__(self):
        self.core_s = 0.0          # [s] CPU in the core's step
        self.tick_s = 0.0          # [s] CPU in whole ticks
        self.ticks = 0
        self.shared = False        # the process's main thread runs other nodes too (run())
        self._first: tuple[float, float] | None = None     # (thread, process) CPU at the first tick's start [s]
        self._last: tuple[float, float] | None = None      # ... at the last tick's end

    def timed(self, fn):
        """``fn`` with its CPU time added to ``core_s``."""
        clock = time.thread_time

        def core(*args, **kwargs):
            c0 = clock()
            try:
                return fn(*args, **kwargs)
            finally:
                self.core_s += clock() - c0
        return core

    def begin(self) -> float:
        # (the process's window encloses the thread's: read first here, last in end())
        p0 = time.process_time() if self._first is None else 0.0
        c0 = time.thread_time()
        if self._first is None:
            self._first = (c0, p0)
        return c0

    def end(self, c0: float, tick_done: bool = True) -> None:
        """``tick_done=False``: part of a tick whose handling goes on in a later callback
        (the --realtime plant steps ahead, then publishes at the tick's wall time)."""
        c1 = time.thread_time()
        self.tick_s += c1 - c0
        self.ticks += tick_done
        self._last = (c1, time.process_time())

    def per_tick_ms(self) -> dict | None:
        """Mean CPU per tick [ms] of each part, None before any tick."""
        if not self.ticks:           # (a tick sets both _first and _last)
            return None
        per = 1e3 / self.ticks
        whole = not self.shared         # (shared: the windows hold the other nodes' ticks too)
        return {"ticks": self.ticks, "core": self.core_s * per, "tick": self.tick_s * per,
                "main_thread": (self._last[0] - self._first[0]) * per if whole else None,
                "process": (self._last[1] - self._first[1]) * per if whole else None}

    @staticmethod
    def of_process(cpus: list["TickCpu"]) -> dict | None:
        """The ``main_thread`` and ``process`` figures of nodes sharing one thread: from
        the first tick any of them began to the last any of them ended, per tick of the
        one that served most [ms]. None before any tick."""
        ran = [c for c in cpus if c.ticks]
        if not ran:
            return None
        ticks = max(c.ticks for c in ran)
        per = 1e3 / ticks
        return {"ticks": ticks,
                "main_thread": (max(c._last[0] for c in ran) - min(c._first[0] for c in ran)) * per,
                "process": (max(c._last[1] for c in ran) - min(c._first[1] for c in ran)) * per}


class GcPauses:
    """Python's cyclic garbage collector, as a node's tick sees it: collections per
    generation, and the wall time of each (``gc.callbacks``): a full (generation 2)
    collection walks every tracked object, 48 ms for the ~100k objects a node holds
    after start-up on this machine (slow phase), ten 5 ms ticks. Written to the stats
    file (``gc``)."""

    def __init__(self):
        self.count = [0, 0, 0]
        self.total_ms = [0.0, 0.0, 0.0]
        self.max_ms = [0.0, 0.0, 0.0]
        self._t0 = 0.0

    def __call__(self, phase: str, info: dict) -> None:
        if phase == "start":
            self._t0 = time.perf_counter()
            return
        g = info["generation"]
        ms = (time.perf_counter() - self._t0) * 1e3
        self.count[g] += 1
        self.total_ms[g] += ms
        self.max_ms[g] = max(self.max_ms[g], ms)

    def summary(self) -> dict:
        return {"collections": list(self.count), "total_ms": [round(x, 3) for x in self.total_ms],
                "max_ms": [round(x, 3) for x in self.max_ms]}


class LocalBus:
    """Messages between nodes of one process (``spacebot node A B ..``, ``launch
    --compose``), handed over as the publisher's message objects, not through DDS.

    A subscription to a suite topic whose publisher (topics.py) runs in the same process
    registers here instead of in DDS; every message the publisher sends is queued for it
    (``publish``), and the loop (:func:`spin_nodes`) delivers the queue in order, a batch
    at a time, before it waits again, so a chain of nodes in one process runs in one
    pass. The DDS send still happens when a reader outside the process is matched (the
    recorder, the other processes, a user's tool); with none it is skipped
    (``SpacebotNode.create_publisher``). Like rclcpp's intra-process communication;
    rclpy has none, and Fast DDS's own intra-process path still serialises, copies and
    wakes the reader per message (74-85 us of CPU per hop, scripts/hop_cost.py).

    The messages are the rclpy objects the publisher built (what TickSync gets with
    ``SPACEBOT_TAKE=rclpy``); the nodes build a new one per tick and never change it once
    sent. The DDS suite checks a composed launch against ``sim``, bit for bit."""

    def __init__(self, hosted):
        self.hosted = frozenset(hosted)
        self.subs: dict[str, list] = {}          # topic -> [(node, callback)]
        self.queue: collections.deque = collections.deque()     # (node, callback, message)

    def is_local(self, topic: str) -> bool:
        """Whether ``topic``'s publisher runs in this process (with another node)."""
        t = BY_NAME.get(topic)
        return len(self.hosted) > 1 and t is not None and t.publisher in self.hosted

    def subscribe(self, topic: str, node, callback) -> None:
        self.subs.setdefault(topic, []).append((node, callback))

    def publish(self, topic: str, msg) -> None:
        for node, cb in self.subs.get(topic, ()):
            self.queue.append((node, cb, msg))


class LocalSubscription:
    """What ``SpacebotNode.create_subscription`` returns for a topic on the LocalBus."""

    def __init__(self, topic: str):
        self.topic_name = topic

    def get_publisher_count(self) -> int:
        return 1          # (its publisher runs in this process: run() builds them all first)


# the LocalBus of this process's nodes (run(); None: one node, or nodes built elsewhere)
_LOCAL_BUS: list = [None]


class SpacebotNode(Node):
    """Node base: parameters from --params-file (config/*.yaml), a Config built from
    them, and a /diagnostics publisher."""

    # the node's pure core and the methods a tick calls on it (TickCpu's ``core``)
    CORE = ("stage", ("step",))

    def __init__(self, name: str):
        # The parameter services (6 per node) and the type-description service are
        # entities the executor waits on at every wake; the suite does not need them, so
        # they start only with SPACEBOT_INTROSPECTION=1 in the environment (e.g. for
        # `ros2 param` on a full ROS install).
        introspect = os.environ.get("SPACEBOT_INTROSPECTION", "0") not in ("", "0")
        # (before Node.__init__, which creates the /parameter_events publisher)
        self.published: dict[str, int] = {}      # messages sent per topic (create_publisher)
        self.resent: dict[str, int] = {}         # lock-step re-sends (not in published)
        self.local_only: dict[str, int] = {}     # ... of those, sent to this process's nodes only
        self.local_bus: LocalBus | None = _LOCAL_BUS[0]
        super().__init__(name, automatically_declare_parameters_from_overrides=True,
                         allow_undeclared_parameters=True, start_parameter_services=introspect,
                         parameter_overrides=[] if introspect else
                         [Parameter("start_type_description_service", value=False)])
        self.stop_requested = lambda: False      # (run() sets it: SIGINT / SIGTERM)
        self.cpu = TickCpu()                     # CPU per tick (run() times the core)
        self.gc = GcPauses()                     # garbage-collector pauses (run() hooks it in)
        # the nodes of this process, their names and CPU accounts (run(); stats file)
        self.process_nodes, self.process_cpus = [name], [self.cpu]
        # spin_loop: 0 wakes on every arrival; > 0 sleeps this long [s] and then serves
        # everything ready at once (the recorder: ~20 messages per wake instead of one)
        self.poll_period = 0.0
        self.stop_linger = 0.1      # [s] after a stop request, before the node goes (run())
        params = nested_parameters(self)
        config_dir = params.pop("config_dir", None) or str(default_config_dir())
        self.config_dir = Path(config_dir)
        self.cfg = Config.from_params(params, self.config_dir) if params.get("robot") \
            else Config(self.config_dir)
        self.params = params
        self._diag_pub = self.create_publisher(DiagnosticArray, "/diagnostics", 10)
        self.faults: dict[str, int] = {}
        self._fault_diag_at: dict[str, float] = {}   # last fault diagnostic per kind [monotonic s]
        from ..timing import TimeParams
        tp = TimeParams.from_config(self.cfg)
        self.report_every = tp.control_rate // tp.diagnostics_rate     # ticks between /diagnostics
        # readiness for the launcher: latched /spacebot/ready once ready_check() holds
        from std_msgs.msg import String
        from rclpy.clock import Clock, ClockType
        self.ready_check = lambda: True
        self._ready_pub = self.create_publisher(String, "/spacebot/ready", LATCHED)
        self._ready_msg = String(data=name)
        self._ready_waits = 0          # readiness checks failed so far (0.1 s apart)
        self._ready_sent = 0           # timer calls since ready (re-sent every 5th)
        self._ready_timer = self.create_timer(0.1, self._check_ready,
                                              clock=Clock(clock_type=ClockType.STEADY_TIME))

    # rclpy gives every publisher and subscription two default QoS-event handlers
    # (incompatible QoS, incompatible type), and the executor rebuilds its wait set with
    # all of them on every wake: in the plant (20 publishers) that was most of the
    # per-tick cost. A mismatch still shows: the launcher's readiness check (every
    # input matched) names the topic that never matches.
    #
    # Every publisher counts what it sends (``published``, per topic; ``resent``: lock-step
    # re-sends of a tick already sent, which the recorder drops as duplicates), written
    # at exit to the ``stats_file`` parameter's path: the launcher compares the counts
    # with the bag's ("loses nothing", issue 6).
    #
    # A topic published in a process of several nodes (LocalBus) goes to its local
    # subscribers as the message object, and to DDS only while a reader outside the
    # process is matched, or always if latched (``local_only``: messages that went nowhere
    # else; still counted in ``published``).
    def create_publisher(self, *args, **kwargs):
        kwargs.setdefault("event_callbacks", PublisherEventCallbacks(use_default_callbacks=False))
        pub = super().create_publisher(*args, **kwargs)
        send, topic = pub.publish, pub.topic_name
        published, resent = self.published, self.resent
        published.setdefault(topic, 0)
        bus = self.local_bus
        if bus is not None and bus.is_local(topic):
            # (a latched topic always goes out: a reader that joins later gets its last
            # sample from the writer's history)
            latched = BY_NAME[topic].qos == "latched"
            readers = (lambda: 1) if latched else pub.get_subscription_count
            local_only = self.local_only

            def publish(msg):
                if readers():
                    send(msg)
                else:
                    local_only[topic] = local_only.get(topic, 0) + 1
                published[topic] += 1
                bus.publish(topic, msg)
        else:
            def publish(msg):
                send(msg)
                published[topic] += 1

        def resend(msg):
            send(msg)
            resent[topic] = resent.get(topic, 0) + 1
        pub.publish, pub.resend = publish, resend
        return pub

    def create_subscription(self, msg_type, topic, callback, qos_profile, **kwargs):
        """A DDS subscription, or for a topic published in this process (``local_bus``,
        message objects only, not ``raw``) a LocalSubscription."""
        bus = self.local_bus
        if bus is not None and bus.is_local(topic) and not kwargs.get("raw"):
            bus.subscribe(topic, self, callback)
            return LocalSubscription(topic)
        kwargs.setdefault("event_callbacks", SubscriptionEventCallbacks(use_default_callbacks=False))
        return super().create_subscription(msg_type, topic, callback, qos_profile, **kwargs)

    # lock-step self-healing: the last tick's outputs, re-sent when a duplicate arrives
    def emit(self, pub, msg) -> None:
        """Publish and remember for :meth:`republish` (lost best-effort messages)."""
        self._last_out.append((pub, msg))
        pub.publish(msg)

    def begin_tick(self) -> None:
        self._last_out = []

    def republish(self) -> None:
        for pub, msg in getattr(self, "_last_out", []):
            pub.resend(msg)

    def write_stats(self) -> None:
        """The publish counts (and :meth:`extra_stats`) as JSON to ``stats_file``, if set."""
        path = self.param("stats_file", "")
        if path:
            stats = {"node": self.get_name(), "published": self.published, "resent": self.resent,
                     "local_only": self.local_only,
                     "cpu_ms_per_tick": self.cpu.per_tick_ms(), "gc": self.gc.summary(),
                     "process_nodes": self.process_nodes,
                     # the process's main thread and all its threads, per tick
                     "process_cpu_ms_per_tick": TickCpu.of_process(self.process_cpus),
                     **self.extra_stats()}
            Path(path).parent.mkdir(parents=True, exist_ok=True)
            Path(path).write_text(json.dumps(stats, indent=1) + "\n")

    def extra_stats(self) -> dict:
        return {}

    def time_core(self) -> None:
        """Count the CPU of the core's per-tick methods (``CORE``) in ``cpu.core_s``
        (instance attributes over the bound methods; a node without a core: nothing)."""
        obj_name, methods = self.CORE
        obj = getattr(self, obj_name, None)
        for method in methods if obj is not None else ():
            if callable(getattr(obj, method, None)):
                setattr(obj, method, self.cpu.timed(getattr(obj, method)))

    def unmatched_outputs(self) -> list[str]:
        """Launched (the launcher sets ``launched`` and ``recording``): this node's
        publishers on suite topics that have not yet matched, in DDS and from their own
        side, the nodes that consume them (topics.CONSUMERS), the recorder when
        recording, and for /diagnostics the launcher. The graph showing a subscriber is
        not enough: a best-effort sample sent before the writer has matched a reader is
        lost to it (the recorder missed 14 ticks of the sensors' topics in one launch).
        Standalone nodes do not wait (empty list)."""
        if not self.param("launched", False):
            return []
        rec = 1 if self.param("recording", False) else 0
        hosted = self.local_bus.hosted if self.local_bus is not None else frozenset()
        out = []
        for pub in self.publishers:
            topic = pub.topic_name
            if topic in BY_NAME:
                need = len(dds_consumers(topic, hosted)) + rec + (1 if topic == "/diagnostics" else 0)
                have = pub.get_subscription_count()
                if have < need:
                    out.append(f"{topic} ({have} of {need} subscribers matched)")
        return out

    def _check_ready(self) -> None:
        # (graph queries cost ~1-3 ms: once ready, only the re-sending goes on)
        if self._ready_sent or (self.ready_check() and not self.unmatched_outputs()):
            # Re-sent every 0.5 s for 60 s, not once: in Fast DDS 2.14 a subscriber that
            # joins later (the launcher) sometimes never gets the transient-local sample,
            # and the launch then restarted a healthy node (README, known issues)
            self._ready_sent += 1
            if self._ready_sent % 5 == 1:
                self._ready_pub.publish(self._ready_msg)
            if self._ready_sent >= 600:
                self._ready_timer.cancel()
            return
        self._ready_waits += 1
        if self._ready_waits % 50 == 0:      # every 5 s: say what is missing
            sync = getattr(self, "sync", None)
            missing = sync.unmatched() if sync else []
            self.get_logger().warning(f"not ready after {self._ready_waits / 10:.0f} s; no publisher "
                                      f"matched on: {', '.join(missing) or '(custom check)'}; "
                                      f"unmatched outputs: {', '.join(self.unmatched_outputs()) or 'none'}; "
                                      f"nodes seen: {', '.join(sorted(self.get_node_names()))}")

    def spin_loop(self) -> None:
        """Spin this node alone (:func:`spin_nodes`)."""
        spin_nodes([self], self.stop_requested)

    def param(self, name: str, default):
        return self.params.get(name, default)

    def fault(self, key: str, message: str, t_ns: int = 0) -> None:
        """Count a rejected input; log its first occurrence; publish a diagnostic (the first
        of each kind at once, then at most one a second: a --realtime node skipping ticks
        would otherwise publish one per tick)."""
        n = self.faults.get(key, 0) + 1
        self.faults[key] = n
        if n == 1:
            self.get_logger().warning(f"{key}: {message} (further ones counted on /diagnostics)")
        now = time.monotonic()
        if n == 1 or now - self._fault_diag_at.get(key, -1e9) >= 1.0:
            self._fault_diag_at[key] = now
            self.publish_diagnostics(t_ns, level=DiagnosticStatus.WARN, message=message)

    def report_rejections(self, rej, t_ns: int) -> None:
        """Report new rejections of a core's Rejections counter (filters)."""
        if rej.total != getattr(self, "_rejected_seen", 0):
            self._rejected_seen = rej.total
            self.fault("rejected_input", rej.last, t_ns)

    def publish_diagnostics(self, t_ns: int, level=DiagnosticStatus.OK, message="ok",
                            values: dict | None = None) -> None:
        arr = DiagnosticArray()
        arr.header.stamp = time_msg(t_ns)
        st = DiagnosticStatus(level=level, name=self.get_name(), message=message,
                              hardware_id="spacebot")
        kv = {f"rejected.{k}": str(v) for k, v in self.faults.items()}
        kv.update({k: str(v) for k, v in (values or {}).items()})
        st.values = [KeyValue(key=k, value=v) for k, v in kv.items()]
        arr.status = [st]
        self._diag_pub.publish(arr)


def spin_nodes(nodes: list, stop_requested) -> None:
    """Spin ``nodes`` (SpacebotNodes of one context) in this thread until
    ``stop_requested()`` or the context shuts down, with one wait set kept for their
    life and every ready queue drained per wake (the suite's default;
    ``SPACEBOT_EXECUTOR=rclpy`` uses rclpy's executor).

    rclpy's executor rebuilds its wait set, through ~10 Python context managers per
    entity, and wraps each callback in a task, for every single message it hands out:
    ~0.1-0.5 ms of CPU per message, a few ms per tick for a node with several inputs.
    Here the handles are held open once, the wait set is only cleared and refilled
    (C calls), and each ready subscription is drained. Same semantics for this suite:
    one thread, callbacks in arrival order per topic, timers and services (the
    nodes' Trigger services) served on every wake. A TickSync node waits only for its
    trigger input and takes the others at that wake
    (``TickSync.quiet_subscriptions``; ``SPACEBOT_WAKE=every`` wakes on every input).
    Nodes with clients or waitables fall back to rclpy's executor (spin_once until a
    stop is requested).

    Several nodes (``spacebot node A B ..``, ``launch --compose``) share the wait set:
    a message one of them publishes to another is the publisher's object on their
    LocalBus, delivered at the end of the same pass (deliver_local) until none is left,
    so a chain of nodes in one process runs one after the other on one core without
    waiting in between. Under --realtime each node's ticks run once the pass has taken
    its messages (TickSync.flush). Their poll period is the longest of theirs."""
    bus = nodes[0].local_bus if len(nodes) > 1 else None
    index = {id(n): i for i, n in enumerate(nodes)}
    syncs = [getattr(n, "sync", None) for n in nodes]
    if os.environ.get("SPACEBOT_EXECUTOR", "lean") == "rclpy" or any(
            list(n.clients) or list(n.waitables) for n in nodes):
        from rclpy.executors import SingleThreadedExecutor
        ex = SingleThreadedExecutor(context=nodes[0].context)
        for n in nodes:
            ex.add_node(n)
        while nodes[0].context.ok() and not stop_requested():
            ex.spin_once(timeout_sec=0.05)
            if bus is not None:           # (no quiet inputs here: every one is waited on)
                deliver_local(bus, index, [()] * len(nodes), syncs)
        return
    from contextlib import ExitStack
    from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
    ctx = nodes[0].context
    poll = max(n.poll_period for n in nodes)
    for sync in syncs:
        if sync is not None:
            sync.deferred = sync.realtime      # (TickSync.flush below)

    # (rclpy's entity lists, changed in place as a node gains or loses an entity)
    entity_lists = [getattr(n, a) for n in nodes for a in ("_subscriptions", "_timers", "_services", "_guards")]

    def count():
        return tuple(map(len, entity_lists))

    while ctx.ok() and not stop_requested():
        subs = [s for n in nodes for s in n.subscriptions]
        timers = [t for n in nodes for t in n.timers]
        srvs = [v for n in nodes for v in n.services]
        guards = [g for n in nodes for g in n.guards]
        with ExitStack() as held:
            for e in (*subs, *timers, *srvs, *guards):
                held.enter_context(e.handle)
            held.enter_context(ctx.handle)
            ws = _rclpy.WaitSet(len(subs), len(guards), len(timers), 0, len(srvs), 0, ctx.handle)
            # (the handles looked up once: rclpy's .handle is a Python property)
            sub_h = [(id(sub), sub.handle) for sub in subs]
            tmr_h = [t.handle for t in timers]
            srv_h = [v.handle for v in srvs]
            grd_h = [g.handle for g in guards]
            by_ptr = {h.pointer: (sub, h) for sub, (_, h) in zip(subs, sub_h)}
            tmr_ptr = {t.handle.pointer: t for t in timers}
            srv_ptr = {v.handle.pointer: v for v in srvs}
            # the node (index) of each subscription and timer: whose quiet inputs a wake takes
            node_of = {e.handle.pointer: i for i, n in enumerate(nodes) for e in (*n.subscriptions, *n.timers)}
            n_ent = count()
            # (rebuilt when a node gains or loses an entity, e.g. a new timer)
            while ctx.ok() and not stop_requested() and n_ent == count():
                ws.clear_entities()
                # (lock-step: inputs that need not wake their node; taken when it wakes)
                quiet = [s.quiet_subscriptions() if s is not None else () for s in syncs]
                quiet_ids = {id(q) for qs in quiet for q in qs}
                for sid, h in sub_h:
                    if sid not in quiet_ids:
                        ws.add_subscription(h)
                for h in tmr_h:
                    ws.add_timer(h)
                for h in srv_h:
                    ws.add_service(h)
                for h in grd_h:
                    ws.add_guard_condition(h)
                if poll:            # batch: sleep, then serve whatever is ready
                    time.sleep(poll)
                    ws.wait(0)
                else:
                    ws.wait(50_000_000)     # [ns]: re-check for a stop request 20 times a second
                woken = set()
                for ptr in ws.get_ready_entities("timer"):
                    tmr = tmr_ptr[ptr]
                    woken.add(node_of[ptr])
                    if tmr.handle.is_timer_ready():     # (rcl: a cancelled timer may show ready)
                        tmr.handle.call_timer()
                        tmr.callback()
                for ptr in ws.get_ready_entities("service"):
                    srv = srv_ptr[ptr]
                    request, header = srv.handle.service_take_request(srv.srv_type.Request)
                    if header is not None:
                        srv.send_response(srv.callback(request, srv.srv_type.Response()), header)
                ready = ws.get_ready_entities("subscription")
                woken.update(node_of[ptr] for ptr in ready)
                # the quiet inputs of each node woken first: what woke it then completes
                # the tick (and stays its trigger, TickSync.quiet_subscriptions). A node
                # not woken leaves them queued (in a process of several nodes most passes
                # are for the others)
                for i in sorted(woken):
                    for sub in quiet[i]:
                        drain(sub)
                for ptr in ready:
                    drain(*by_ptr[ptr])
                for i in sorted(woken):
                    if syncs[i] is not None:
                        syncs[i].flush()
                if bus is not None:
                    deliver_local(bus, index, quiet, syncs)


def deliver_local(bus: LocalBus, index: dict, quiet: list, syncs: list) -> None:
    """Deliver the LocalBus's queue until it is empty (ticks it completes publish more), a
    batch at a time: each receiving node first takes its quiet DDS inputs (what its tick
    may still need from other processes), then the batch's messages, then runs what they
    completed (TickSync.flush; under --realtime the newest complete tick)."""
    while bus.queue:
        batch = list(bus.queue)
        bus.queue.clear()
        touched = sorted({index[id(node)] for node, _, _ in batch})
        for i in touched:
            for sub in quiet[i]:
                drain(sub)
        for _, cb, msg in batch:
            cb(msg)
        for i in touched:
            if syncs[i] is not None:
                syncs[i].flush()


def drain(sub, handle=None) -> None:
    """Take every queued message of ``sub`` and run its callback on each (the caller
    holds the subscription's handle, ``handle`` if given); a callback marked
    ``takes_reception_time`` (TickSync's) also gets when DDS received the message (rmw
    ``received_timestamp``, system clock [ns])."""
    cb = sub.callback
    take = (handle or sub.handle).take_message
    msg_type, raw = sub.msg_type, sub.raw
    if getattr(cb, "takes_reception_time", False):
        while (taken := take(msg_type, raw)) is not None:
            cb(taken[0], taken[1]["received_timestamp"])
    else:
        while (taken := take(msg_type, raw)) is not None:
            cb(taken[0])


def run(node_cls, args=None, names=None) -> int:
    """ros2/demos-style main: init, spin, clean shutdown on Ctrl-C, SIGTERM or external
    shutdown. ``node_cls``: a SpacebotNode class, or a list of them to run in this
    process on one context (``spacebot node A B ..``: :func:`spin_nodes`); ``names``:
    their node names, given so that the messages between them take the LocalBus.

    rclpy installs no signal handlers here: SIGINT/SIGTERM only set
    ``node.stop_requested``, which the node's loop polls (at least every 50 ms), and the
    node is destroyed and rclpy shut down in the main thread. rclpy's own handler shuts
    the context down from another thread, which can race a C call of the main thread:
    the recorder, which takes messages outside any wait set, once died of SIGSEGV at
    stop and left its bag without metadata.

    Nodes sharing a process share its main thread: each still times its own ticks and
    core (TickCpu ``tick``, ``core``), but ``main_thread`` and ``process`` belong to
    the process: None in each node's ``cpu_ms_per_tick``, the process's in every one's
    ``process_cpu_ms_per_tick`` (TickCpu.of_process), and the garbage-collector counts
    are the process's (``process_nodes`` in the stats file names who shares them)."""
    import faulthandler
    from rclpy.signals import SignalHandlerOptions
    # a crash in C (rclpy, Fast DDS) prints every thread's Python stack to stderr, so the
    # node's log says where it died (a recorder once died of SIGSEGV at stop, after its
    # bag was closed: README, Known issues)
    faulthandler.enable()
    classes = list(node_cls) if isinstance(node_cls, (list, tuple)) else [node_cls]
    label = "+".join(c.__name__ for c in classes)
    stop = threading.Event()
    # started by hand under a real-time policy (chrt): the DDS sender thread in the
    # normal class, as the launcher's profiles put it under --sched fifo (before rclpy
    # creates the participant)
    dds_note = sender_thread_profile_for_realtime(label)
    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: stop.set())
    nodes: list = []
    pauses = GcPauses()            # (the process's collections, whichever node runs)
    rc = 0
    _LOCAL_BUS[0] = LocalBus(names) if names and len(classes) > 1 else None
    try:
        for cls in classes:
            node = cls()
            nodes.append(node)
            node.stop_requested = stop.is_set
            node.time_core()
            node.gc = pauses
        names = [n.get_name() for n in nodes]
        bus = _LOCAL_BUS[0]
        if bus is not None and bus.hosted != frozenset(names):
            raise ValueError(f"node names {names} are not the {sorted(bus.hosted)} given")
        for node in nodes:
            node.process_nodes, node.process_cpus = names, [n.cpu for n in nodes]
            node.cpu.shared = len(nodes) > 1
        gc.callbacks.append(pauses)
        # A process's first log line costs 20 ms here (70-94 ms in a loaded --realtime
        # run): rcl's logging backend sets up its log file then. Logged now, before time
        # starts, not at a node's first fault: a composed chain's first late-input
        # warning at the contact had stalled it for 60-90 ms (15-22 missed ticks).
        nodes[0].get_logger().info(f"up: {', '.join(names)} (pid {os.getpid()})")
        if dds_note is not None:
            line, warn = dds_note
            (nodes[0].get_logger().warning if warn else nodes[0].get_logger().info)(line)
        # (rclpy.experimental.EventsExecutor would cut the per-wake cost, but in this
        # rclpy it does not return on SIGTERM, so nodes would not stop cleanly)
        spin = (lambda: spin_nodes(nodes, stop.is_set)) if len(nodes) > 1 else nodes[0].spin_loop
        prof_dir = os.environ.get("SPACEBOT_PROFILE")      # where the time goes, per process
        if prof_dir:
            import cProfile
            prof = cProfile.Profile()
            try:
                prof.runcall(spin)
            finally:
                Path(prof_dir).mkdir(parents=True, exist_ok=True)
                prof.dump_stats(str(Path(prof_dir) / f"{'+'.join(names)}.prof"))
        else:
            spin()
        linger = max(n.stop_linger for n in nodes)
        if stop.is_set() and linger > 0:
            # stopped from outside, maybe right after publishing: best-effort samples still
            # on their way are dropped when this participant goes, so give the subscribers
            # (the recorder polls every 5 ms) a moment to take them first
            time.sleep(linger)
        rc = max(getattr(n, "exit_code", 0) for n in nodes)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except Exception as exc:   # one line, not a traceback, for bad config and the like
        print(f"[{label}] error: {exc}", file=sys.stderr)
        rc = 1
    finally:
        if pauses in gc.callbacks:
            gc.callbacks.remove(pauses)
        for node in nodes:
            try:
                node.write_stats()       # (the loop has ended: the counts are final)
            except OSError as exc:
                print(f"[{type(node).__name__}] error: stats_file: {exc}", file=sys.stderr)
                rc = rc or 1
            node.destroy_node()
        rclpy.try_shutdown()
    return rc
