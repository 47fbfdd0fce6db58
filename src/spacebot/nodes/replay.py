"""``spacebot replay BAG [--topics T ...] [--rate R] [--clock]``: re-publish a recording.

The serialized messages of the bag go out as they are (rclpy publishes raw CDR bytes),
with each topic's QoS from spacebot/topics.py (reliable depth 10 for a topic the suite
does not know). Pacing follows the bag's log time divided by ``rate`` (0: as fast as
possible); with ``--clock`` a rosgraph_msgs/Clock carrying the bag time is published
before the messages of each instant, so nodes with use_sim_time follow the recording.
Before the first message the replay waits (``--wait`` seconds at most) until every topic
has a subscriber, so a node started just before is not missed, and then ``--settle``
seconds more (default 1): a publisher sees a subscription before the subscriber's side
of DDS discovery is done, and a subscriber still matching the new endpoints can drop
the samples that come meanwhile (without the settle, a recorder lost 0.1-2.4 s of some
or all of its topics in 7 of 16 replays of the 12 s golden bag at rate 1, after the
first 0.12 s, in DDS: none reached its callback; with 1 s, none in 8).

Typical use: run the observer and isolator nodes on recorded sensor streams::

    spacebot node observer --ros-args --params-file config/observer.yaml ... &
    spacebot node isolator --ros-args ... &
    spacebot replay BAG --topics /estimation/attitude /estimation/velocity \\
        /estimation/target_position /sensors/joint_states /sensors/vscmg /actuators/applied

(/actuators/applied: what the plant's actuators applied, the observer's thrust input;
a bag recorded before session 35 has only /actuators/command, the same in a lock-step
run: asked for /actuators/applied, or for every topic, replay then publishes that as
/actuators/applied too, and says so.)
"""
from __future__ import annotations

import sys
import time
from pathlib import Path

REPLAY_QOS_DEPTH = 1000      # reliable topics: keep-last depth of the replay's publishers
# (the observer's thrust input, and what a bag recorded before it existed holds in its stead)
LEGACY_APPLIED = ("/actuators/applied", "/actuators/command")


def select_connections(connections, topics: list[str] | None):
    """The bag's connections to replay for ``topics`` (None: all), the topics each goes
    out on (by connection id), and a notice (or None). Asked for /actuators/applied, or
    for every topic, a bag that has none (recorded before session 35: without it an
    observer node waits for ever) has its /actuators/command published as
    /actuators/applied too (the same in a lock-step run), and as itself where asked for."""
    conns = [c for c in connections if topics is None or c.topic in topics]
    out_topics = {c.id: (c.topic,) for c in conns}
    new, old = LEGACY_APPLIED
    notice = None
    if (topics is None or new in topics) and not any(c.topic == new for c in connections):
        older = [c for c in connections if c.topic == old]
        if older:
            notice = (f"no {new} (recorded before session 35): publishing its {old} as {new} "
                      f"(the same in a lock-step run)")
            conns += [c for c in older if c.id not in out_topics]
            out_topics.update({c.id: out_topics.get(c.id, ()) + (new,) for c in older})
    return conns, out_topics, notice


def replay(bag: str | Path, topics: list[str] | None = None, rate: float = 1.0, clock: bool = False,
           wait_s: float = 5.0, progress: bool = False, sync: str | None = None,
           sync_timeout: float = 0.5, timing: dict | None = None, settle_s: float = 1.0) -> dict[str, int]:
    """Re-publish ``bag`` (module docstring). With ``sync`` (a topic the replayed nodes
    publish, e.g. /isolator/contact) the replay is lock-step like the plant: after the
    messages of one instant it waits for ``sync`` stamped at that instant, and re-sends
    them every ``sync_timeout`` s until it comes (the nodes' TickSync fills a lost input,
    or re-publishes the outputs of a tick already done), so nothing is lost to best-effort
    delivery. Returns the messages published per topic (re-sends not counted); a
    ``timing`` dict gets ``send_s``, the wall time from the first message sent to the
    last (subscriber wait and exit excluded)."""
    import rclpy
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from rosbags.highlevel import AnyReader
    from rosgraph_msgs.msg import Clock

    from ..bag.typestore import typestore
    from ..topics import BY_NAME
    from .common import msg_class, qos_for, standalone_node
    from .convert import time_msg
    from .recorder_node import stamp_ns

    from ..bag.reader import bag_path
    bag = bag_path(bag)
    if rate < 0:
        raise ValueError(f"--rate: expected >= 0, got {rate}")
    if settle_s < 0:
        raise ValueError(f"--settle: expected >= 0 s, got {settle_s}")
    counts: dict[str, int] = {}
    with standalone_node("spacebot_replay") as node:     # (Ctrl-C: KeyboardInterrupt, exit 130)
        with AnyReader([bag], default_typestore=typestore()) as reader:
            conns, out_topics, notice = select_connections(reader.connections, topics)
            if notice:
                print(f"replay: {bag.name}: {notice}", file=sys.stderr)
            if topics:
                missing = sorted(set(topics) - {t for ts in out_topics.values() for t in ts})
                if missing:
                    raise ValueError(f"{bag}: no topic {', '.join(missing)} in the bag")
            pubs = {}
            for c, topic in ((c, t) for c in conns for t in out_topics[c.id]):
                if topic in pubs:
                    continue
                qos = qos_for(topic) if topic in BY_NAME else QoSProfile(depth=10)
                if qos.reliability == ReliabilityPolicy.RELIABLE:
                    qos = QoSProfile(depth=max(qos.depth, REPLAY_QOS_DEPTH), reliability=qos.reliability,
                                     durability=qos.durability, history=qos.history)
                pubs[topic] = node.create_publisher(msg_class(c.msgtype), topic, qos)
                counts[topic] = 0
            clock_pub = node.create_publisher(Clock, "/clock", 10) if clock else None
            synced = {"t": -1}
            if sync:
                if sync not in BY_NAME:
                    raise ValueError(f"--sync: {sync} is not a topic of the suite")
                node.create_subscription(msg_class(BY_NAME[sync].type), sync,
                                         lambda raw: synced.__setitem__("t", max(synced["t"], stamp_ns(raw))),
                                         qos_for(sync), raw=True)
            deadline = time.monotonic() + wait_s
            while time.monotonic() < deadline and any(p.get_subscription_count() == 0 for p in pubs.values()):
                rclpy.spin_once(node, timeout_sec=0.05)
            settled = time.monotonic() + settle_s        # the subscribers' side of discovery
            while time.monotonic() < settled:
                rclpy.spin_once(node, timeout_sec=0.05)
            total = sum(c.msgcount for c in conns)
            bar = None
            if progress:
                from tqdm import tqdm
                bar = tqdm(total=total, unit="msg", desc=f"replay {bag.name}", leave=False)
            t_bag0, t_wall0 = None, time.monotonic()
            sent = {"first": None}
            group: list = []            # the messages of one log instant

            def flush():
                if not group:
                    return
                t_g = group[0][1]
                if clock_pub is not None:
                    clock_pub.publish(Clock(clock=time_msg(t_g)))
                if sent["first"] is None:
                    sent["first"] = time.monotonic()
                for topic, _, data in group:
                    pubs[topic].publish(data)
                # (no spin per message: an executor pass costs ~0.1-0.5 ms, which held
                # replay below the suite's 200 Hz; only --sync has a subscription to serve)
                tries = 0
                while sync and synced["t"] < t_g:
                    t_sent = time.monotonic()
                    while synced["t"] < t_g and time.monotonic() - t_sent < sync_timeout:
                        rclpy.spin_once(node, timeout_sec=0.005)
                    if synced["t"] >= t_g:
                        break
                    tries += 1
                    if tries > 20:
                        raise TimeoutError(f"--sync {sync}: nothing stamped {t_g * 1e-9:.3f} s after "
                                           f"{tries} re-sends (are the nodes running?)")
                    for topic, _, data in group:
                        pubs[topic].publish(data)
                group.clear()

            for conn, t_ns, raw in reader.messages(connections=conns):
                if group and t_ns != group[0][1]:
                    flush()
                if t_bag0 is None:
                    t_bag0 = t_ns
                if rate > 0 and not group:
                    due = t_wall0 + (t_ns - t_bag0) * 1e-9 / rate
                    while (dt := due - time.monotonic()) > 0:
                        time.sleep(min(dt, 0.01))
                data = bytes(raw)
                for topic in out_topics[conn.id]:
                    group.append((topic, t_ns, data))
                    counts[topic] += 1
                if bar is not None:
                    bar.update(1)
            flush()
            if timing is not None and sent["first"] is not None:
                timing["send_s"] = time.monotonic() - sent["first"]
            if bar is not None:
                bar.close()
            # let reliable publishers hand their queues to the subscribers before exit
            t_end = time.monotonic() + 1.0
            while time.monotonic() < t_end:
                rclpy.spin_once(node, timeout_sec=0.05)
    return counts


def main(argv=None) -> int:
    import argparse
    ap = argparse.ArgumentParser(prog="spacebot-replay", description=__doc__.splitlines()[0])
    ap.add_argument("bag")
    ap.add_argument("--topics", nargs="*", default=None)
    ap.add_argument("--rate", type=float, default=1.0)
    ap.add_argument("--clock", action="store_true")
    a = ap.parse_args(argv)
    print(replay(a.bag, a.topics, a.rate, a.clock, progress=sys.stderr.isatty()))
    return 0
