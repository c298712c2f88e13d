#!/usr/bin/env python3
"""Interop peer for skytrack-bag: re-writes a bag with independent writers, so we can check that
we read what they write.

usage: bag_rewrite.py SRC DST_DIR DST_MCAP
  SRC       bag to copy (read with rosbags AnyReader)
  DST_DIR   rosbag2 directory written by rosbags (storage mcap, format version 9); every
            message is decoded and re-serialized by rosbags
  DST_MCAP  bare .mcap written by mcap-ros2-support with lz4 chunks, messages re-encoded from
            plain dicts against the schema text in SRC
"""
import sys
from pathlib import Path

from mcap.writer import CompressionType
from mcap_ros2.writer import Writer as McapWriter
from rosbags.highlevel import AnyReader
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.typesys import Stores, get_typestore

from bag_check import plain


def main():
    src, dst_dir, dst_mcap = sys.argv[1:4]
    with AnyReader([Path(src)], default_typestore=get_typestore(Stores.ROS2_JAZZY)) as reader:
        ts = reader.typestore
        with Writer(Path(dst_dir), version=9, storage_plugin=StoragePlugin.MCAP) as writer, open(dst_mcap, 'wb') as f:
            mwriter = McapWriter(f, compression=CompressionType.LZ4, chunk_size=4096)
            conns = {}
            schemas = {}
            for conn, t, raw in reader.messages():
                msg = reader.deserialize(raw, conn.msgtype)
                if conn.topic not in conns:
                    conns[conn.topic] = writer.add_connection(conn.topic, conn.msgtype, typestore=ts)
                    schemas[conn.topic] = mwriter.register_msgdef(conn.msgtype, conn.msgdef.data)
                writer.write(conns[conn.topic], t, ts.serialize_cdr(msg, conn.msgtype))
                mwriter.write_message(conn.topic, schemas[conn.topic], plain(msg), log_time=t, publish_time=t)
            mwriter.finish()


if __name__ == '__main__':
    main()
