#!/usr/bin/env python3
"""Re-encodes a bag's JPEG images with OpenCV, as `image_transport`'s compressed plugin does
(cv::imencode, 4:2:0 chroma subsampling by default), and copies every other message as it is.

usage: bag_jpeg_opencv.py SRC DST_DIR [--quality Q]
  SRC       bag whose `.../compressed` topics hold sensor_msgs/CompressedImage (jpeg or png),
            e.g. one `skytrack synth --compressed jpeg:90` wrote (its encoder writes 4:4:4)
  DST_DIR   rosbag2 directory (storage mcap) written by rosbags; the config.yaml next to SRC's
            files, if any, is copied too
Used for the live benchmark's camera: a camera's JPEG stream is 4:2:0, which decodes about a
third faster than 4:4:4.
"""
import argparse
import shutil
from pathlib import Path

import cv2
import numpy as np
from rosbags.highlevel import AnyReader
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.typesys import Stores, get_typestore


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("src")
    ap.add_argument("dst")
    ap.add_argument("--quality", type=int, default=90)
    a = ap.parse_args()
    src = Path(a.src)
    with AnyReader([src], default_typestore=get_typestore(Stores.ROS2_JAZZY)) as reader:
        ts = reader.typestore
        with Writer(Path(a.dst), version=9, storage_plugin=StoragePlugin.MCAP) as writer:
            conns = {}
            for conn, t, raw in reader.messages():
                if conn.topic not in conns:
                    conns[conn.topic] = writer.add_connection(conn.topic, conn.msgtype, typestore=ts)
                if conn.msgtype == "sensor_msgs/msg/CompressedImage":
                    msg = reader.deserialize(raw, conn.msgtype)
                    image = cv2.imdecode(np.frombuffer(bytes(msg.data), np.uint8), cv2.IMREAD_COLOR)
                    if image is None:
                        raise SystemExit(f"{src}: {conn.topic} at {t}: cannot decode the image")
                    ok, data = cv2.imencode(".jpg", image, [cv2.IMWRITE_JPEG_QUALITY, a.quality])
                    if not ok:
                        raise SystemExit(f"{conn.topic} at {t}: cv2.imencode failed")
                    msg.format = "bgr8; jpeg compressed bgr8"
                    msg.data = data.reshape(-1)
                    raw = ts.serialize_cdr(msg, conn.msgtype)
                writer.write(conns[conn.topic], t, raw)
    config = (src if src.is_dir() else src.parent) / "config.yaml"
    if config.exists():
        shutil.copy(config, Path(a.dst) / "config.yaml")


if __name__ == "__main__":
    main()
