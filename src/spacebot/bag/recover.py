"""``spacebot recover BAG [--out DIR]``: rebuild a bag whose writer was killed.

After SIGKILL (or power loss) the recorder leaves an MCAP file without its summary and
footer and no metadata.yaml, which rosbags and ``ros2 bag`` refuse. Every chunk the
recorder closed was flushed to disk (spacebot/bag/writer.py: chunks of ~1 MiB of
uncompressed messages, about 1-2 s of the 200 Hz suite), so the file is read here as a
stream, record by record, up to the first incomplete one; the messages read are written
to a new, complete bag (same topics, types, QoS, custom data when known). What is lost
is the chunk that was open at the kill.
"""
from __future__ import annotations

from pathlib import Path

from .writer import BagWriter


def read_truncated(mcap_path: Path):
    """(channels {id: (topic, msgtype)}, [(channel id, log_time, data)], error or None)."""
    from mcap.records import Channel, Message, Schema
    from mcap.stream_reader import StreamReader
    schemas, channels, msgs, err = {}, {}, [], None
    with open(mcap_path, "rb") as f:
        try:
            for rec in StreamReader(f, skip_magic=False).records:
                if isinstance(rec, Schema):
                    schemas[rec.id] = rec.name
                elif isinstance(rec, Channel):
                    channels[rec.id] = (rec.topic, schemas.get(rec.schema_id, ""))
                elif isinstance(rec, Message):
                    msgs.append((rec.channel_id, rec.log_time, bytes(rec.data)))
        except Exception as exc:            # the truncated tail: stop there
            err = f"{type(exc).__name__}: {exc}"
    return channels, msgs, err


def recover(bag: str | Path, out: str | Path | None = None) -> dict:
    bag = Path(bag)
    files = sorted(bag.glob("*.mcap")) if bag.is_dir() else [bag]
    if not files or not files[0].exists():
        raise FileNotFoundError(f"{bag}: no .mcap file to recover")
    out = Path(out) if out else bag.with_name(bag.name + "_recovered")
    channels, msgs, err = read_truncated(files[0])
    if not msgs:
        raise ValueError(f"{files[0]}: no complete chunk to recover ({err})")
    with BagWriter(out, {"spacebot.recovered_from": str(files[0])}) as w:
        for cid, (topic, msgtype) in channels.items():
            w.add_topic(topic, msgtype or None)
        for cid, t_ns, data in sorted(msgs, key=lambda m: m[1]):
            w.write_raw(channels[cid][0], t_ns, data)
        counts = dict(w.counts)
    return {"recovered": str(out), "messages": len(msgs), "topics": counts,
            "last_time_s": max(m[1] for m in msgs) * 1e-9, "stopped_at": err}
