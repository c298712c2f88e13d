#!/usr/bin/env python3
"""Interop peer for `skytrack run`: subscribes to /tf, /tf_static and /diagnostics with Cyclone
DDS (tf2's QoS: /tf reliable volatile, /tf_static reliable transient-local) and prints what
arrived.

usage: ros_sub.py [--expect N] [--timeout S] [--idle S]

Prints `{"ready": true}` once both tf readers matched a writer, then, when N /tf messages and a
diagnostics message have arrived (or the timeout passed, or nothing came for --idle seconds after
the first /tf), one JSON line: {"tf": [msg...], "tf_static": [msg...], "diagnostics": [...]},
each tf message a list of {stamp_ns, frame_id, child, t: [x,y,z], q: [x,y,z,w]}.
"""
import argparse
import json
import sys
import time

import ros_types as rt
from cyclonedds.core import Policy, Qos
from cyclonedds.domain import DomainParticipant
from cyclonedds.sub import DataReader
from cyclonedds.topic import Topic
from cyclonedds.util import duration


def tf_json(m):
    return [
        {
            "stamp_ns": rt.stamp_ns(ts.header.stamp),
            "frame_id": ts.header.frame_id,
            "child": ts.child_frame_id,
            "t": [ts.transform.translation.x, ts.transform.translation.y, ts.transform.translation.z],
            "q": [ts.transform.rotation.x, ts.transform.rotation.y, ts.transform.rotation.z, ts.transform.rotation.w],
        }
        for ts in m.transforms
    ]


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--expect", type=int, default=1)
    ap.add_argument("--timeout", type=float, default=60.0)
    ap.add_argument("--idle", type=float, default=10.0)
    a = ap.parse_args()

    dp = DomainParticipant(rt.domain_id())
    reliable = Policy.Reliability.Reliable(duration(seconds=1))
    tf = DataReader(
        dp,
        Topic(dp, rt.dds_topic("/tf"), rt.TFMessage),
        qos=Qos(reliable, Policy.Durability.Volatile, Policy.History.KeepLast(1000)),
    )
    tf_static = DataReader(
        dp,
        Topic(dp, rt.dds_topic("/tf_static"), rt.TFMessage),
        qos=Qos(reliable, Policy.Durability.TransientLocal, Policy.History.KeepLast(100)),
    )
    diag = DataReader(
        dp,
        Topic(dp, rt.dds_topic("/diagnostics"), rt.DiagnosticArray),
        qos=Qos(reliable, Policy.Durability.Volatile, Policy.History.KeepLast(100)),
    )
    out = {"tf": [], "tf_static": [], "diagnostics": []}
    start = time.monotonic()
    ready = False
    last_tf = None
    while time.monotonic() - start < a.timeout:
        if not ready and tf.get_matched_publications() and tf_static.get_matched_publications():
            ready = True
            print(json.dumps({"ready": True}), flush=True)
        for m in rt.valid(tf.take(N=100)):
            out["tf"].append(tf_json(m))
            last_tf = time.monotonic()
        for m in rt.valid(tf_static.take(N=100)):
            out["tf_static"].append(tf_json(m))
        for m in rt.valid(diag.take(N=100)):
            out["diagnostics"].append(
                [
                    {
                        "level": int(s.level),
                        "name": s.name,
                        "message": s.message,
                        "values": {kv.key: kv.value for kv in s.values},
                    }
                    for s in m.status
                ]
            )
        if len(out["tf"]) >= a.expect and out["diagnostics"] and out["tf_static"]:
            # One more diagnostics period, so its counters include the last frame.
            if time.monotonic() - last_tf > 1.5:
                break
        if last_tf is not None and time.monotonic() - last_tf > a.idle:
            break
        time.sleep(0.01)
    print(json.dumps(out), flush=True)
    if not ready:
        print("the tf readers never matched a writer", file=sys.stderr)
        sys.exit(2)


if __name__ == "__main__":
    main()
