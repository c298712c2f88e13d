"""Prints, as JSON, every message of one topic of a bag as decoded by rosbags (AnyReader, which
parses the message definitions stored in the bag), to check our output with an independent reader.

usage: read_topic.py BAG TOPIC
"""
import json
import sys
from pathlib import Path

from rosbags.highlevel import AnyReader


def plain(v):
    if hasattr(v, "__dataclass_fields__"):
        return {k: plain(getattr(v, k)) for k in v.__dataclass_fields__}
    if isinstance(v, (list, tuple)):
        return [plain(x) for x in v]
    if hasattr(v, "tolist"):
        return v.tolist()
    return v


def main(bag, topic):
    out = []
    with AnyReader([Path(bag)]) as reader:
        conns = [c for c in reader.connections if c.topic == topic]
        if not conns:
            sys.exit(f"{bag}: no topic {topic}")
        for conn, _, raw in reader.messages(connections=conns):
            out.append({"type": conn.msgtype, "msg": plain(reader.deserialize(raw, conn.msgtype))})
    json.dump(out, sys.stdout)


if __name__ == "__main__":
    main(sys.argv[1], sys.argv[2])
