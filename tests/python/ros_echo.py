#!/usr/bin/env python3
"""Interop peer for `skytrack play`: a Cyclone DDS subscriber that records what arrives.

usage: ros_echo.py TOPIC:TYPE[,TOPIC:TYPE...] --expect N [--timeout S]

TYPE is the rosbag2 name (sensor_msgs/msg/Image). Readers are reliable, volatile, keep last 100.
Prints `{"ready": true}` once every reader matched a writer, then, when N messages in all
arrived (or the timeout passed), one JSON line {topic: [{stamp_ns, recv, ...}]} where images
carry width, height, encoding and crc32 of their data and CameraInfo carries its k matrix.
"""
import argparse
import json
import sys
import time
import zlib

import ros_types as rt
from cyclonedds.core import Policy, Qos
from cyclonedds.domain import DomainParticipant
from cyclonedds.sub import DataReader
from cyclonedds.topic import Topic
from cyclonedds.util import duration


def summary(m):
    out = {"stamp_ns": rt.stamp_ns(m.header.stamp)} if hasattr(m, "header") else {}
    if isinstance(m, (rt.Image, rt.CompressedImage)):
        data = bytes(m.data)
        out.update(len=len(data), crc32=zlib.crc32(data))
        if isinstance(m, rt.Image):
            out.update(width=int(m.width), height=int(m.height), encoding=m.encoding)
    if isinstance(m, rt.CameraInfo):
        out.update(k=list(m.k), width=int(m.width), height=int(m.height))
    return out


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("topics")
    ap.add_argument("--expect", type=int, required=True)
    ap.add_argument("--timeout", type=float, default=60.0)
    a = ap.parse_args()
    dp = DomainParticipant(rt.domain_id())
    qos = Qos(Policy.Reliability.Reliable(duration(seconds=1)), Policy.Durability.Volatile, Policy.History.KeepLast(100))
    readers = {}
    for spec in a.topics.split(","):
        topic, type_name = spec.split(":")
        if type_name not in rt.BY_ROS_NAME:
            sys.exit(f"no IDL type for {type_name} (topic {topic})")
        readers[topic] = DataReader(dp, Topic(dp, rt.dds_topic(topic), rt.BY_ROS_NAME[type_name]), qos=qos)
    got = {t: [] for t in readers}
    ready = False
    start = time.monotonic()
    while time.monotonic() - start < a.timeout:
        if not ready and all(r.get_matched_publications() for r in readers.values()):
            ready = True
            print(json.dumps({"ready": True}), flush=True)
        for topic, r in readers.items():
            for m in rt.valid(r.take(N=100)):
                s = summary(m)
                s["recv"] = time.monotonic()
                got[topic].append(s)
        if sum(len(v) for v in got.values()) >= a.expect:
            break
        time.sleep(0.002)
    print(json.dumps(got), flush=True)


if __name__ == "__main__":
    main()
