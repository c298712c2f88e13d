#!/usr/bin/env python3
"""Benchmark peer for `skytrack run`: a Cyclone DDS camera that publishes a bag's images and
CameraInfo at a fixed rate and a /tf subscriber in the same process, so that one clock measures
each frame's latency from image write to the /tf of that stamp.

usage: ros_latency.py BAG --rate HZ [--repeat K] [--now-stamps] [--wrap] [--python-serialize]

K times the bag's frame count are sent, the bag played forward, then backward, and so on, so the
scene moves continuously (--wrap: from the start again each time, so everything jumps back).

The bag's images may be raw (sensor_msgs/Image) or compressed (<image_topic>/compressed).
--now-stamps: each frame is stamped with the wall clock at its write, and "stamp_ms" gives the
latency from that stamp to this script's reception of the /tf (what a tf2 listener sees).

Prints one JSON line: {"rate", "achieved_hz", "sent", "received", "latency_ms": [...],
"write_ms": [...]}. latency_ms: from the image write's return to skytrack's publication of that
frame's /tf (its DDS source timestamp; same machine, same wall clock), so it is transport in +
processing, and not this script's slow Python receive loop. write_ms: how long Cyclone's
write of one image took. Each image is serialized once up front and only its header stamp (the
8 bytes after the 4-byte CDR encapsulation) is patched per write, as a camera driver writes a
frame buffer it already holds: Python's IDL serializer takes ~18 ms for a 0.5 MB JPEG, CPU that
a real camera driver does not spend and that would be taken from the node on a 2-core machine.
(--python-serialize writes through the serializer instead.) Stamps are rewritten per repeat so
each sent frame is unique.
"""
import argparse
import json
import sys
import time
from pathlib import Path

import ros_types as rt
from cyclonedds._clayer import ddspy_write
from cyclonedds.core import Policy, Qos
from cyclonedds.domain import DomainParticipant
from cyclonedds.pub import DataWriter
from cyclonedds.sub import DataReader
from cyclonedds.topic import Topic
from cyclonedds.util import duration
from rosbags.highlevel import AnyReader


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("bag")
    ap.add_argument("--rate", type=float, required=True)
    ap.add_argument("--repeat", type=int, default=1)
    ap.add_argument("--image-topic", default="/camera/image_raw")
    ap.add_argument("--info-topic", default="/camera/camera_info")
    ap.add_argument("--now-stamps", action="store_true")
    ap.add_argument("--python-serialize", action="store_true")
    ap.add_argument("--wrap", action="store_true")
    a = ap.parse_args()
    frames = []
    with AnyReader([Path(a.bag)]) as reader:
        topics = {c.topic for c in reader.connections}
        image_type = rt.Image
        if a.image_topic not in topics and a.image_topic + "/compressed" in topics:
            a.image_topic += "/compressed"
            image_type = rt.CompressedImage
        conns = [c for c in reader.connections if c.topic in (a.image_topic, a.info_topic)]
        infos = {}
        for conn, _t, raw in reader.messages(connections=conns):
            if conn.topic == a.info_topic:
                m = rt.CameraInfo.deserialize(bytes(raw))
                infos[rt.stamp_ns(m.header.stamp)] = m
            else:
                m = image_type.deserialize(bytes(raw))
                m.data = bytes(m.data)
                frames.append(m)
    pairs = [(img, infos[rt.stamp_ns(img.header.stamp)]) for img in frames]
    serialized = [bytearray(img.serialize()) for img, _ in pairs]
    for buf in serialized:
        if buf[:2] != b"\x00\x01":
            sys.exit(f"unexpected CDR encapsulation {bytes(buf[:4])!r}: cannot patch stamps")

    dp = DomainParticipant(rt.domain_id())
    qos = Qos(Policy.Reliability.BestEffort, Policy.Durability.Volatile, Policy.History.KeepLast(5))
    wi = DataWriter(dp, Topic(dp, rt.dds_topic(a.image_topic), image_type), qos=qos)
    wc = DataWriter(dp, Topic(dp, rt.dds_topic(a.info_topic), rt.CameraInfo), qos=qos)
    tf = DataReader(
        dp,
        Topic(dp, rt.dds_topic("/tf"), rt.TFMessage),
        qos=Qos(Policy.Reliability.Reliable(duration(seconds=1)), Policy.Durability.Volatile, Policy.History.KeepLast(1000)),
    )
    end = time.monotonic() + 30
    while not (wi.get_matched_subscriptions() and wc.get_matched_subscriptions() and tf.get_matched_publications()):
        if time.monotonic() > end:
            sys.exit("skytrack run did not match within 30 s")
        time.sleep(0.05)
    time.sleep(0.5)

    sent = {}
    recv = {}
    arrived = {}
    write_ms = []
    started = time.monotonic()
    period = 1.0 / a.rate
    next_t = time.monotonic()
    n = 0
    base = [rt.stamp_ns(img.header.stamp) for img, _ in pairs]
    n_frames = len(pairs)
    # Forward, then backward, then forward...: the scene moves on continuously (only the motion
    # reverses), as a camera's stream does; with --wrap the bag restarts, and every restart makes
    # each robot and ball jump back to where it started, which no camera shows.
    cycle = list(range(n_frames))
    if not a.wrap and n_frames > 2:
        cycle += list(range(n_frames - 2, 0, -1))
    order = [cycle[j % len(cycle)] for j in range(a.repeat * n_frames)]
    for j, i in enumerate(order):
        (img, info), buf = pairs[i], serialized[i]
        # a unique stamp per sent frame: the bag's, shifted by the send count
        s = base[i] + j * 10**9 * 1000
        if a.now_stamps:
            s = time.time_ns()
        t = rt.Time(s // 10**9, s % 10**9)
        img.header.stamp = t
        info.header.stamp = t
        wc.write(info)
        w0 = time.time()
        if a.python_serialize:
            wi.write(img)
        else:
            buf[4:8] = t.sec.to_bytes(4, "little", signed=True)
            buf[8:12] = t.nanosec.to_bytes(4, "little")
            if ddspy_write(wi._ref, bytes(buf)) < 0:
                sys.exit("image write failed")
        sent[s] = time.time()
        write_ms.append((sent[s] - w0) * 1e3)
        n += 1
        next_t += period
        while True:
            for m in rt.valid(tf.take(N=100)):
                if m.transforms:
                    st = rt.stamp_ns(m.transforms[0].header.stamp)
                    recv.setdefault(st, m.sample_info.source_timestamp / 1e9)
                    arrived.setdefault(st, time.time_ns())
            left = next_t - time.monotonic()
            if left <= 0:
                break
            time.sleep(min(left, 0.002))
    achieved = n / (time.monotonic() - started)
    end = time.monotonic() + 5
    while time.monotonic() < end and len(recv) < len(sent):
        for m in rt.valid(tf.take(N=100)):
            if m.transforms:
                st = rt.stamp_ns(m.transforms[0].header.stamp)
                recv.setdefault(st, m.sample_info.source_timestamp / 1e9)
                arrived.setdefault(st, time.time_ns())
        time.sleep(0.002)
    lat = [(recv[s] - sent[s]) * 1e3 for s in sent if s in recv]
    stamp_ms = [(arrived[s] - s) / 1e6 for s in sent if s in arrived] if a.now_stamps else []
    print(
        json.dumps(
            {"rate": a.rate, "achieved_hz": achieved, "sent": len(sent), "received": len(lat), "latency_ms": lat, "write_ms": write_ms, "stamp_ms": stamp_ms}
        ),
        flush=True,
    )


if __name__ == "__main__":
    main()
