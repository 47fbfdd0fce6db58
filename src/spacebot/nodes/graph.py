"""``spacebot graph [--wait S] [--json] [--check]``: who is on the ROS 2 graph.

The suite's ``ros2 node list`` and ``ros2 topic info -v`` (there is no ``ros2`` CLI
here): after ``--wait`` seconds of DDS discovery it lists the nodes it sees in this
``ROS_DOMAIN_ID``, and for each topic of the suite (spacebot/topics.py) the nodes that
publish it and subscribe to it, against the topic's publisher and consumers in
``topics.CONSUMERS`` (what a node of the suite subscribes to through DDS). Use it to
check a graph of nodes started by hand, on one machine or several (README, Running
nodes by hand): a node it does not see, or an expected subscriber missing, is named.
Nodes that share a process (``spacebot node A B``, ``launch --compose``) take the topics
published in it from their LocalBus, not through DDS, so those subscriptions are not on
the graph (shown as ``local?``). ``--check`` exits 1 when a node of the suite (the
recorder apart) is not seen.
"""
from __future__ import annotations

import json
import sys
import time

from .registry import NODES

SUITE_NODES = tuple(n for n in NODES if n != "recorder")     # (the recorder is optional)


def survey(endpoints: dict, nodes: list[str]) -> dict:
    """What the graph shows against what the suite expects. ``endpoints``: topic ->
    (publisher node names, subscriber node names) as seen; ``nodes``: the node names
    seen. Returns {nodes, missing_nodes, topics: {topic: {publishers, subscribers,
    expected_publisher, missing_publisher, missing_subscribers}}}; a missing subscriber
    whose node is seen is one that may take the topic locally (composed with the
    publisher)."""
    from ..topics import CONSUMERS, TOPICS
    seen = set(nodes)
    out = {"nodes": sorted(seen), "missing_nodes": [n for n in SUITE_NODES if n not in seen], "topics": {}}
    for t in TOPICS:
        pubs, subs = endpoints.get(t.name, ((), ()))
        expected_pub = t.publisher if t.publisher in SUITE_NODES else None
        out["topics"][t.name] = {
            "publishers": sorted(set(pubs)), "subscribers": sorted(set(subs)),
            "expected_publisher": expected_pub,
            "missing_publisher": expected_pub is not None and expected_pub not in pubs,
            "missing_subscribers": [c for c in CONSUMERS.get(t.name, ()) if c not in subs]}
    return out


def text(s: dict) -> str:
    """The survey as the table ``spacebot graph`` prints."""
    lines = [f"nodes seen ({len(s['nodes'])}): {', '.join(s['nodes']) or 'none'}"]
    if s["missing_nodes"]:
        lines.append(f"nodes of the suite not seen: {', '.join(s['missing_nodes'])}")
    seen = set(s["nodes"])
    w = max(len(k) for k in s["topics"])
    for name, t in s["topics"].items():
        pub = ", ".join(t["publishers"]) or "-"
        if t["missing_publisher"]:
            pub += f" (expected {t['expected_publisher']}: NOT SEEN)"
        miss = [f"{c} ({'local?' if c in seen else 'MISSING'})" for c in t["missing_subscribers"]]
        subs = ", ".join(t["subscribers"] + miss) or "-"
        lines.append(f"{name:<{w}}  pub: {pub}  sub: {subs}")
    return "\n".join(lines)


def graph(wait_s: float = 2.0) -> dict:
    """Discover for ``wait_s`` seconds, then :func:`survey` the graph."""
    if not wait_s >= 0:
        raise ValueError(f"--wait: expected >= 0 s, got {wait_s}")
    import rclpy

    from ..topics import TOPICS
    from .common import standalone_node
    with standalone_node("spacebot_graph") as node:
        t_end = time.monotonic() + wait_s
        while time.monotonic() < t_end:
            rclpy.spin_once(node, timeout_sec=0.05)
        me = node.get_name()
        nodes = [n for n in node.get_node_names() if n != me]
        endpoints = {t.name: ([i.node_name for i in node.get_publishers_info_by_topic(t.name)],
                              [i.node_name for i in node.get_subscriptions_info_by_topic(t.name)
                               if i.node_name != me]) for t in TOPICS}
    return survey(endpoints, nodes)


def main(wait_s: float, as_json: bool, check: bool, out=sys.stdout) -> int:
    s = graph(wait_s)
    print(json.dumps(s, indent=2) if as_json else text(s), file=out)
    if check and s["missing_nodes"]:
        print(f"spacebot graph: nodes of the suite not seen: {', '.join(s['missing_nodes'])}", file=sys.stderr)
        return 1
    return 0
