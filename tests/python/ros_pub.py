#!/usr/bin/env python3
"""Interop peer for `skytrack run`: publishes a bag's sensor_msgs/Image (or CompressedImage) and
CameraInfo with Cyclone DDS, an independent DDS implementation, the way a camera driver would.

usage: ros_pub.py BAG [--image-topic T] [--info-topic T] [--rate HZ] [--frames N]
                      [--reliability best_effort|reliable] [--match-timeout S]
                      [--info-offset-ns N]

Each frame: its CameraInfo, then its image (same stamp, as the bag has them), then a pause of
1/rate. Waits first until skytrack's readers have matched both writers. Prints one JSON line:
{"published": [stamp_ns, ...], "topic": image topic}. Exit 2 when no reader matched in time.
"""
import argparse
import json
import sys
import time
from pathlib import Path

import ros_types as rt
from cyclonedds.core import Policy, Qos
from cyclonedds.domain import DomainParticipant
from cyclonedds.pub import DataWriter
from cyclonedds.topic import Topic
from cyclonedds.util import duration
from rosbags.highlevel import AnyReader


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("bag")
    ap.add_argument("--image-topic", default="/camera/image_raw")
    ap.add_argument("--info-topic", default="/camera/camera_info")
    ap.add_argument("--rate", type=float, default=5.0)
    ap.add_argument("--frames", type=int, default=0, help="0: all")
    ap.add_argument("--reliability", choices=["best_effort", "reliable"], default="best_effort")
    ap.add_argument("--match-timeout", type=float, default=20.0)
    ap.add_argument(
        "--info-offset-ns", type=int, default=0, help="shift CameraInfo stamps (to test unpaired frames)"
    )
    a = ap.parse_args()

    with AnyReader([Path(a.bag)]) as reader:
        by_topic = {c.topic: c for c in reader.connections}
        compressed = a.image_topic + "/compressed"
        if a.image_topic in by_topic:
            image_topic, image_type = a.image_topic, rt.Image
        elif compressed in by_topic:
            image_topic, image_type = compressed, rt.CompressedImage
        else:
            sys.exit(f"{a.bag} has neither {a.image_topic} nor {compressed}: {sorted(by_topic)}")
        if a.info_topic not in by_topic:
            sys.exit(f"{a.bag} has no {a.info_topic}: {sorted(by_topic)}")
        infos = {}
        images = []
        conns = [by_topic[image_topic], by_topic[a.info_topic]]
        for conn, _t, raw in reader.messages(connections=conns):
            if conn.topic == a.info_topic:
                m = rt.CameraInfo.deserialize(bytes(raw))
                infos[rt.stamp_ns(m.header.stamp)] = m
            else:
                m = image_type.deserialize(bytes(raw))
                m.data = bytes(m.data)
                images.append(m)
    if a.frames:
        images = images[: a.frames]

    reliability = (
        Policy.Reliability.BestEffort
        if a.reliability == "best_effort"
        else Policy.Reliability.Reliable(duration(seconds=1))
    )
    qos = Qos(reliability, Policy.Durability.Volatile, Policy.History.KeepLast(5))
    dp = DomainParticipant(rt.domain_id())
    image_writer = DataWriter(dp, Topic(dp, rt.dds_topic(image_topic), image_type), qos=qos)
    info_writer = DataWriter(dp, Topic(dp, rt.dds_topic(a.info_topic), rt.CameraInfo), qos=qos)

    deadline = time.monotonic() + a.match_timeout
    while not (image_writer.get_matched_subscriptions() and info_writer.get_matched_subscriptions()):
        if time.monotonic() > deadline:
            print(
                f"no reader matched {image_topic} and {a.info_topic} within {a.match_timeout} s",
                file=sys.stderr,
            )
            sys.exit(2)
        time.sleep(0.05)
    # Matching is announced before the reader's side has finished; give it a moment.
    time.sleep(0.5)

    published = []
    for img in images:
        s = rt.stamp_ns(img.header.stamp)
        info = infos.get(s)
        if info is not None:
            if a.info_offset_ns:
                t = rt.stamp_ns(info.header.stamp) + a.info_offset_ns
                info.header.stamp = rt.Time(t // 10**9, t % 10**9)
            info_writer.write(info)
        img.header.stamp = rt.Time(img.header.stamp.sec, img.header.stamp.nanosec)
        image_writer.write(img)
        published.append(s)
        time.sleep(1.0 / a.rate)
    if a.reliability == "reliable":
        image_writer.wait_for_acks(duration(seconds=5))
    time.sleep(0.5)
    print(json.dumps({"published": published, "topic": image_topic}), flush=True)


if __name__ == "__main__":
    main()
