"""The CPU one rclpy publish costs, in a tight loop and after a sleep, as in a node.

A node of the suite sleeps between its ticks (5 ms at 200 Hz), and on this VM the code
it then runs is slower than in a loop: its caches go cold while the process sleeps.
This measures it with no subscriber (so no delivery, and nothing else woken), on a
geometry_msgs/QuaternionStamped: ``publish`` (rclpy's message object, as the nodes
publish), ``publish_raw`` (bytes serialized before), ``serialize`` (rclpy's
serialize_message alone, no DDS), and a pure-Python loop of fixed work as the
reference that stays warm. Each is timed with the thread's CPU clock, ``--samples``
times, after a sleep of ``--sleep`` seconds between samples (0: the tight loop).

Prints one JSON object: the median and p90 CPU per call [us] of each, for each sleep.
Session 25, medians, loop against after 5 ms: in a slow phase publish 41 against 160 us,
raw 12 against 79, serialize 23 against 137, the Python loop 445 against 482; in a fast
one (``reference_us`` 26) 7.9 against 61, 3.3 against 48, 7.6 against 53, 105 against
201 (README, Known issues).

    .venv/bin/python scripts/publish_cost.py [--samples 600] [--sleep 0 0.005]

Set ROS_DOMAIN_ID to a free domain (and ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST).
"""
from __future__ import annotations

import argparse
import json
import time


def _python_work() -> float:
    x = 0.0
    for j in range(2000):
        x += j * 0.5
    return x


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--samples", type=int, default=600, help="calls timed per case")
    ap.add_argument("--sleep", type=float, nargs="+", default=[0.0, 0.005],
                    help="seconds slept before each timed call (0: a tight loop)")
    a = ap.parse_args()
    if a.samples < 10:
        ap.error("--samples must be at least 10")
    import rclpy
    from geometry_msgs.msg import QuaternionStamped
    from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
    from rclpy.serialization import serialize_message
    rclpy.init()
    node = rclpy.create_node("publish_cost")
    pub = node.create_publisher(QuaternionStamped, "/publish_cost",
                                QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE,
                                           history=HistoryPolicy.KEEP_LAST))
    msg = QuaternionStamped()
    raw = serialize_message(msg)
    cases = {"publish": lambda: pub.publish(msg), "publish_raw": lambda: pub.publish(raw),
             "serialize": lambda: serialize_message(msg), "python_loop": _python_work}
    out = {}
    try:
        for sleep in a.sleep:
            for name, call in cases.items():
                cpu = []
                for _ in range(a.samples):
                    if sleep > 0:
                        time.sleep(sleep)
                    t0 = time.thread_time()
                    call()
                    cpu.append(time.thread_time() - t0)
                cpu.sort()
                out.setdefault(f"sleep_{sleep:g}_s", {})[name] = {
                    "median_us": round(1e6 * cpu[len(cpu) // 2], 1), "p90_us": round(1e6 * cpu[int(0.9 * len(cpu))], 1)}
    finally:
        node.destroy_node()
        rclpy.shutdown()
    print(json.dumps(out, indent=1))


if __name__ == "__main__":
    main()
