"""What one DDS hop costs between rclpy nodes in one process and across processes.

A relay chain: ``head`` publishes a sensor_msgs/JointState on /hop0, relay i takes
/hop{i-1} and publishes it on /hop{i}, and ``head`` sends the next round when /hopN
comes back (best effort, the suite's sensor QoS). Every node spins the suite's kind of
loop: one rclpy wait set kept for the run, every ready queue drained per wake
(nodes.common.SpacebotNode.spin_loop, reduced to subscriptions).

- ``same``: head and the N relays in one process, one wait set over all of them
  (Fast DDS then delivers inside the participant, without the shared-memory transport);
- ``processes``: head and each relay in a process of its own, as ``spacebot launch``
  runs the suite.

Prints one JSON object: wall time and CPU (all the chain's processes) per round and per
hop. Session 21 (three runs, reference_us 27-61): 74-85 us of CPU per hop in one
process against 251-306 us across processes, a round 3.0-3.5x slower; the suite makes
~33 deliveries per tick across its processes (README, Known issues).

    .venv/bin/python scripts/hop_cost.py [--relays 5] [--rounds 2000]

Set ROS_DOMAIN_ID to a free domain (and ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST).
"""
from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from contextlib import ExitStack


def _node(name, topic_in, topic_out, on_message=None):
    import rclpy
    from rclpy.event_handler import PublisherEventCallbacks, SubscriptionEventCallbacks
    from rclpy.qos import qos_profile_sensor_data as qos
    from sensor_msgs.msg import JointState
    node = rclpy.create_node(name)
    pub = node.create_publisher(JointState, topic_out, qos,
                                event_callbacks=PublisherEventCallbacks(use_default_callbacks=False))
    node.create_subscription(JointState, topic_in, on_message or pub.publish, qos,
                             event_callbacks=SubscriptionEventCallbacks(use_default_callbacks=False))
    return node, pub


def _spin(nodes, done) -> None:
    """The lean loop over every subscription of ``nodes`` until ``done()``."""
    from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
    subs = [s for n in nodes for s in n.subscriptions]
    ctx = nodes[0].context
    with ExitStack() as held:
        for s in subs:
            held.enter_context(s.handle)
        held.enter_context(ctx.handle)
        ws = _rclpy.WaitSet(len(subs), 0, 0, 0, 0, 0, ctx.handle)
        by_ptr = {s.handle.pointer: s for s in subs}
        while not done():
            ws.clear_entities()
            for s in subs:
                ws.add_subscription(s.handle)
            ws.wait(100_000_000)
            for ptr in ws.get_ready_entities("subscription"):
                s = by_ptr[ptr]
                while (taken := s.handle.take_message(s.msg_type, s.raw)) is not None:
                    s.callback(taken[0])


def _head(relays: int, rounds: int, in_process: bool) -> dict:
    from sensor_msgs.msg import JointState
    count = [0]

    def back(msg):
        count[0] += 1
        if count[0] < rounds:
            pub.publish(msg)
    head, pub = _node("hop_head", f"/hop{relays}", "/hop0", back)
    nodes = [head] + ([_node(f"hop_relay{i}", f"/hop{i - 1}", f"/hop{i}")[0] for i in range(1, relays + 1)]
                      if in_process else [])
    deadline = time.monotonic() + 30.0
    while (pub.get_subscription_count() < 1 or head.count_publishers(f"/hop{relays}") < 1) \
            and time.monotonic() < deadline:
        time.sleep(0.1)
    time.sleep(1.0)                   # (every relay matched along the chain)
    msg = JointState(name=[f"j{i}" for i in range(7)], position=[0.1] * 7)
    t0, c0 = time.perf_counter(), time.process_time()
    pub.publish(msg)
    _spin(nodes, lambda: count[0] >= rounds or time.perf_counter() - t0 > 120.0)
    return {"rounds": count[0], "wall_s": time.perf_counter() - t0, "cpu_s": time.process_time() - c0}


def _relay(i: int) -> None:
    """One relay process: relays until its stdin closes, then prints its CPU seconds."""
    import threading
    node, _ = _node(f"hop_relay{i}", f"/hop{i - 1}", f"/hop{i}")
    closed = threading.Event()
    threading.Thread(target=lambda: (sys.stdin.read(), closed.set()), daemon=True).start()
    c0 = time.process_time()
    _spin([node], closed.is_set)
    print(time.process_time() - c0, flush=True)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--relays", type=int, default=5)
    ap.add_argument("--rounds", type=int, default=2000)
    ap.add_argument("--relay", type=int, default=None, help=argparse.SUPPRESS)   # (a relay process)
    args = ap.parse_args()
    import rclpy
    rclpy.init()
    if args.relay is not None:
        _relay(args.relay)
        return 0
    out = {"relays": args.relays, "hops_per_round": args.relays + 1}
    same = _head(args.relays, args.rounds, in_process=True)
    procs = [subprocess.Popen([sys.executable, __file__, "--relay", str(i)], stdin=subprocess.PIPE,
                              stdout=subprocess.PIPE, text=True, env=dict(os.environ))
             for i in range(1, args.relays + 1)]
    try:
        apart = _head(args.relays, args.rounds, in_process=False)
    finally:
        relay_cpu = [float(p.communicate(input="", timeout=60)[0] or "nan") for p in procs]
    apart["cpu_s"] += sum(relay_cpu)
    for label, r in (("same_process", same), ("processes", apart)):
        n = max(1, r["rounds"])
        out[label] = {"rounds": r["rounds"], "wall_us_per_round": 1e6 * r["wall_s"] / n,
                      "cpu_us_per_round": 1e6 * r["cpu_s"] / n,
                      "cpu_us_per_hop": 1e6 * r["cpu_s"] / n / out["hops_per_round"]}
    print(json.dumps(out, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
