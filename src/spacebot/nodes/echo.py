"""``spacebot echo TOPIC [--count N] [--timeout S] [--fields F ...] [--json]``: print a topic.

ROS 2 comes here as pip wheels, without the ``ros2`` CLI, so this is the suite's
``ros2 topic echo``: it subscribes to one topic of the suite (spacebot/topics.py) with
that topic's reliability and durability (a latched topic, ``/observer/alarm`` or
``/control/mode``, gives its last message at once) and a 1000-deep queue, takes the
serialized messages and decodes them with the bags' typestore (bag/typestore.py), and
prints one line per message: the header stamp [s] and the fields, nested messages
flattened to dotted names (``force_world.y``), times as seconds, numeric sequences as
lists, floats in full precision. ``--fields`` picks fields by dotted name or prefix
(``m_ext_c``, ``header``); ``--json`` prints one JSON object per line instead, for
scripts. With ``--count N`` it exits 0 after N messages; ``--timeout S`` stops after S
seconds of wall time, and fails (exit 2, one line naming the publishers it sees) when
fewer than N messages came (without ``--count``: none). A message the typestore cannot
decode is a ``#`` line, and the echo goes on.
"""
from __future__ import annotations

import json
import math
import sys
import time

import numpy as np

ECHO_QUEUE_DEPTH = 1000     # [messages] the subscription's keep-last depth (printing is slow)
TIME_TYPE = "builtin_interfaces/msg/Time"


def flatten(msg, prefix: str = "") -> dict[str, object]:
    """Dotted field name -> value of a rosbags message: nested messages flattened,
    ``builtin_interfaces/Time`` as float seconds, numpy arrays and sequences as lists
    (sequences of messages flattened per element, ``name[i].field``). The fields are the
    message definition's (rosbags' dataclasses also carry its constants and type name)."""
    from ..bag.typestore import typestore
    out: dict[str, object] = {}
    for name, _ in typestore().fielddefs[msg.__msgtype__][1]:
        v = getattr(msg, name)
        key = f"{prefix}{name}"
        if getattr(v, "__msgtype__", None) == TIME_TYPE:
            out[key] = v.sec + v.nanosec * 1e-9
        elif hasattr(v, "__dataclass_fields__"):
            out.update(flatten(v, key + "."))
        elif isinstance(v, np.ndarray):
            out[key] = v.tolist()
        elif isinstance(v, (list, tuple)):
            if v and hasattr(v[0], "__dataclass_fields__"):
                for i, e in enumerate(v):
                    out.update(flatten(e, f"{key}[{i}]."))
            else:
                out[key] = list(v)
        else:
            out[key] = v.item() if isinstance(v, np.generic) else v
    return out


def select(flat: dict[str, object], fields: list[str] | None) -> dict[str, object]:
    """The entries of ``flat`` named by ``fields`` (a dotted name or a prefix of one:
    ``header`` takes ``header.stamp`` and ``header.frame_id``); all when None. An unknown
    name is a ValueError listing the fields there are."""
    if not fields:
        return flat
    out: dict[str, object] = {}
    for f in fields:
        hit = {k: v for k, v in flat.items() if k == f or k.startswith(f + ".") or k.startswith(f + "[")}
        if not hit:
            raise ValueError(f"--fields: no field {f!r} (fields: {', '.join(flat)})")
        out.update(hit)
    return out


def _text(v) -> str:
    if isinstance(v, float):
        return repr(v) if math.isfinite(v) else str(v)
    if isinstance(v, list):
        return "[" + ", ".join(_text(e) for e in v) + "]"
    return str(v)


def format_line(msg, fields: list[str] | None = None, as_json: bool = False) -> str:
    """One message as the line ``echo`` prints: ``STAMP  name=value ...`` (STAMP the
    header stamp [s] with 9 decimals, ``-`` for a message without header; the stamp is
    not repeated among the fields unless asked for), or one JSON object with ``stamp``
    first."""
    flat = flatten(msg)
    stamp = flat.get("header.stamp", flat.get("clock"))
    if not fields:
        flat.pop("header.stamp", None)          # (the line's stamp)
    sel = select(flat, fields)
    if as_json:
        return json.dumps({"stamp": stamp, **sel}, allow_nan=True)
    head = f"{stamp:.9f}" if isinstance(stamp, float) else "-"
    return head + "  " + " ".join(f"{k}={_text(v)}" for k, v in sel.items())


def echo(topic: str, count: int | None = None, timeout: float | None = None,
         fields: list[str] | None = None, as_json: bool = False, out=sys.stdout) -> int:
    """Print ``topic``'s messages (module docstring); the number printed."""
    from ..topics import BY_NAME
    if topic not in BY_NAME:
        raise ValueError(f"{topic}: not a topic of the suite (topics: {', '.join(BY_NAME)})")
    if count is not None and count < 1:
        raise ValueError(f"--count: expected a positive number, got {count}")
    if timeout is not None and not timeout > 0:
        raise ValueError(f"--timeout: expected > 0 s, got {timeout}")
    import rclpy
    from rclpy.qos import QoSProfile

    from ..bag.typestore import typestore
    from .common import msg_class, qos_for, standalone_node
    t = BY_NAME[topic]
    ts = typestore()
    q = qos_for(topic)
    qos = QoSProfile(depth=ECHO_QUEUE_DEPTH, reliability=q.reliability, durability=q.durability,
                     history=q.history)
    printed = {"n": 0}

    def on_raw(raw: bytes):
        if count is not None and printed["n"] >= count:
            return
        try:
            msg = ts.deserialize_cdr(raw, t.type)
        except Exception as exc:            # (a message rosbags cannot decode: say so, go on)
            print(f"# {topic}: undecodable message ({len(raw)} bytes): {exc}", file=out, flush=True)
            return
        print(format_line(msg, fields, as_json), file=out, flush=True)    # (unknown --fields: ValueError)
        printed["n"] += 1

    with standalone_node("spacebot_echo") as node:
        node.create_subscription(msg_class(t.type), topic, on_raw, qos, raw=True)
        t0 = time.monotonic()
        while count is None or printed["n"] < count:
            if timeout is not None and time.monotonic() - t0 > timeout:
                if printed["n"] >= (count or 1):
                    break
                pubs = node.count_publishers(topic)
                got = f"{printed['n']} of {count} messages" if count else "no message"
                raise TimeoutError(f"{topic}: {got} in {timeout:g} s ({pubs} publisher{'s' if pubs != 1 else ''})")
            rclpy.spin_once(node, timeout_sec=0.05)
    return printed["n"]
