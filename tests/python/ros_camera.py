#!/usr/bin/env python3
"""Robustness peer for `skytrack run`: a Cyclone DDS camera that misbehaves on purpose. It plays
a bag's images (raw or compressed) and CameraInfo, cycling through them with a unique stamp per
sent frame, best effort as camera drivers do.

usage: ros_camera.py BAG [--image-topic T[,T2..] --info-topic I[,I2..]] [--frames N] [--rate HZ | --overload K] [--pause-after I --pause S]
                         [--no-info FROM:TO] [--scale-fx-from I --scale F] [--corrupt I,...]

--overload K: first 4 frames at 1 Hz, then reads skytrack's /diagnostics "processing mean (ms)"
and sends the rest at K times the rate that figure allows.
--pause-after I --pause S: the camera goes silent for S seconds after frame I, then goes on.
--no-info A:B: frames A..B-1 are sent without their CameraInfo.
--scale-fx-from I --scale F: from frame I on, the CameraInfo's fx and fy (K and P) times F.
--corrupt I,...: these frames' pixel data is cut short (raw) or garbled (compressed).
Several cameras (comma-separated topics, one info topic per image topic): their frames go in
lockstep, frame i of every camera with the same new stamp offset, so they stay one moment.

Prints one JSON line: {"published": [[stamp_ns, bag_index], ...], "rate": the rate used,
"processing_ms": the figure read (overload only)}. Exit 2 when skytrack's readers did not match.
"""
import argparse
import copy
import json
import sys
import time
from pathlib import Path

import ros_types as rt
from cyclonedds.core import Policy, Qos
from cyclonedds.domain import DomainParticipant
from cyclonedds.pub import DataWriter
from cyclonedds.sub import DataReader
from cyclonedds.topic import Topic
from cyclonedds.util import duration
from rosbags.highlevel import AnyReader

CYCLE_NS = 1000 * 10**9


def load(bag, image_topic, info_topic):
    with AnyReader([Path(bag)]) as reader:
        by_topic = {c.topic: c for c in reader.connections}
        compressed = image_topic + "/compressed"
        if image_topic in by_topic:
            topic, kind = image_topic, rt.Image
        elif compressed in by_topic:
            topic, kind = compressed, rt.CompressedImage
        else:
            sys.exit(f"{bag} has neither {image_topic} nor {compressed}")
        infos, images = {}, []
        for conn, _t, raw in reader.messages(connections=[by_topic[topic], by_topic[info_topic]]):
            if conn.topic == info_topic:
                m = rt.CameraInfo.deserialize(bytes(raw))
                infos[rt.stamp_ns(m.header.stamp)] = m
            else:
                m = kind.deserialize(bytes(raw))
                m.data = bytes(m.data)
                images.append(m)
    return topic, kind, [(img, infos[rt.stamp_ns(img.header.stamp)]) for img in images]


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("bag")
    ap.add_argument("--image-topic", default="/camera/image_raw")
    ap.add_argument("--info-topic", default="/camera/camera_info")
    ap.add_argument("--frames", type=int, default=0, help="0: the bag's frames once")
    ap.add_argument("--rate", type=float, default=2.0)
    ap.add_argument("--overload", type=float, default=0.0)
    ap.add_argument("--pause-after", type=int, default=-1)
    ap.add_argument("--pause", type=float, default=0.0)
    ap.add_argument("--no-info", default="")
    ap.add_argument("--scale-fx-from", type=int, default=-1)
    ap.add_argument("--scale", type=float, default=1.0)
    ap.add_argument("--corrupt", default="")
    a = ap.parse_args()

    image_topics, info_topics = a.image_topic.split(","), a.info_topic.split(",")
    if len(image_topics) != len(info_topics):
        sys.exit(f"{len(image_topics)} image topics but {len(info_topics)} info topics")
    cams = [load(a.bag, t, i) for t, i in zip(image_topics, info_topics)]
    if len({len(c[2]) for c in cams}) != 1:
        sys.exit(f"the cameras have different frame counts: {[len(c[2]) for c in cams]}")
    pairs = cams[0][2]
    frames = a.frames or len(pairs)
    no_info = range(*map(int, a.no_info.split(":"))) if a.no_info else range(0)
    corrupt = {int(i) for i in a.corrupt.split(",") if i}

    dp = DomainParticipant(rt.domain_id())
    qos = Qos(Policy.Reliability.BestEffort, Policy.Durability.Volatile, Policy.History.KeepLast(5))
    writers = [
        (
            DataWriter(dp, Topic(dp, rt.dds_topic(topic), kind), qos=qos),
            DataWriter(dp, Topic(dp, rt.dds_topic(info_topic), rt.CameraInfo), qos=qos),
            kind,
            cam_pairs,
        )
        for (topic, kind, cam_pairs), info_topic in zip(cams, info_topics)
    ]
    diag = DataReader(
        dp,
        Topic(dp, rt.dds_topic("/diagnostics"), rt.DiagnosticArray),
        qos=Qos(Policy.Reliability.Reliable(duration(seconds=1)), Policy.Durability.Volatile, Policy.History.KeepLast(100)),
    )
    deadline = time.monotonic() + 30
    while not all(wi.get_matched_subscriptions() and wc.get_matched_subscriptions() for wi, wc, _, _ in writers):
        if time.monotonic() > deadline:
            print(f"no reader matched {image_topics} and {info_topics}", file=sys.stderr)
            sys.exit(2)
        time.sleep(0.05)
    time.sleep(0.5)

    rate = a.overload and 1.0 or a.rate
    processing_ms = None
    published = []
    next_t = time.monotonic()
    for i in range(frames):
        if a.overload and i == 4:
            # The node's own figure for how long a frame takes, from its latest report.
            end = time.monotonic() + 5
            while processing_ms is None and time.monotonic() < end:
                for m in rt.valid(diag.take(N=100)):
                    for s in m.status:
                        v = {kv.key: kv.value for kv in s.values}
                        if float(v.get("processing mean (ms)", "0")) > 0:
                            processing_ms = float(v["processing mean (ms)"])
                time.sleep(0.05)
            if processing_ms is None:
                sys.exit("no /diagnostics with a processing time within 5 s")
            rate = a.overload * 1000.0 / processing_ms
            next_t = time.monotonic()
        index = i % len(pairs)
        s = rt.stamp_ns(pairs[index][0].header.stamp) + (i // len(pairs)) * CYCLE_NS
        for wi, wc, kind, cam_pairs in writers:
            img, info = cam_pairs[index]
            cs = rt.stamp_ns(img.header.stamp) + (i // len(pairs)) * CYCLE_NS
            stamp = rt.Time(cs // 10**9, cs % 10**9)
            img, info = copy.copy(img), copy.copy(info)
            img.header = rt.Header(stamp, img.header.frame_id)
            info.header = rt.Header(stamp, info.header.frame_id)
            if a.scale_fx_from >= 0 and i >= a.scale_fx_from:
                k, p = list(info.k), list(info.p)
                k[0] *= a.scale
                k[4] *= a.scale
                p[0] *= a.scale
                p[5] *= a.scale
                info.k, info.p = k, p
            if i in corrupt:
                if kind is rt.Image:
                    img.data = img.data[: len(img.data) // 2]
                else:
                    img.data = b"\xff\xd8 not a jpeg" + img.data[100:200]
            if i not in no_info:
                wc.write(info)
            wi.write(img)
        published.append([s, index])
        if i == a.pause_after:
            time.sleep(a.pause)
            next_t = time.monotonic()
        next_t += 1.0 / rate
        left = next_t - time.monotonic()
        if left > 0:
            time.sleep(left)
    time.sleep(0.5)
    print(json.dumps({"published": published, "rate": rate, "processing_ms": processing_ms}), flush=True)


if __name__ == "__main__":
    main()
