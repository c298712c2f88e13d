#!/usr/bin/env python3
"""Interop peer for skytrack-bag: reads a bag with an independent implementation and prints
every message, fully decoded, as JSON on stdout.

usage: bag_check.py rosbags PATH   # rosbags AnyReader (rosbag2 directory or bare .mcap)
       bag_check.py mcap FILE      # mcap + mcap-ros2-support, with CRC checks and the summary

rosbags also re-serializes each decoded message (`cdr_hex`): the golden bytes our encoder must
match.
"""
import dataclasses
import json
import sys
from pathlib import Path

import numpy as np


def plain(v):
    """A JSON-ready copy of a decoded message: dicts of fields, lists for arrays."""
    if isinstance(v, np.ndarray):
        return v.tolist()
    if isinstance(v, (bytes, bytearray, memoryview)):
        return list(bytes(v))
    if isinstance(v, (list, tuple)):
        return [plain(x) for x in v]
    if isinstance(v, np.generic):
        return v.item()
    if dataclasses.is_dataclass(v):
        # rosbags lists constants (upper case by ROS rule) and __msgtype__ as fields: skip them.
        return {
            f.name: plain(getattr(v, f.name))
            for f in dataclasses.fields(v)
            if not f.name.startswith('__') and not f.name.isupper()
        }
    if hasattr(v, '__slots__') and not isinstance(v, (int, float, str, bool)):
        return {k: plain(getattr(v, k)) for k in v.__slots__}
    return v


def read_rosbags(path):
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_typestore

    out = []
    with AnyReader([Path(path)], default_typestore=get_typestore(Stores.ROS2_JAZZY)) as reader:
        for conn, t, raw in reader.messages():
            msg = reader.deserialize(raw, conn.msgtype)
            out.append({
                'topic': conn.topic,
                'type': conn.msgtype,
                'log_time': t,
                'msg': plain(msg),
                'raw_hex': bytes(raw).hex(),
                'cdr_hex': bytes(reader.typestore.serialize_cdr(msg, conn.msgtype)).hex(),
            })
        info = {'message_count': reader.message_count, 'start_time': reader.start_time, 'end_time': reader.end_time}
    return {'info': info, 'messages': out}


def read_mcap(path):
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    out = []
    with open(path, 'rb') as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()], validate_crcs=True)
        header = reader.get_header()
        summary = reader.get_summary()
        if summary is None or summary.statistics is None:
            raise SystemExit(f'{path}: no summary or no statistics')
        info = {
            'profile': header.profile,
            'message_count': summary.statistics.message_count,
            'chunk_count': len(summary.chunk_indexes),
            'chunk_compression': sorted({c.compression for c in summary.chunk_indexes}),
            'every_chunk_has_message_indexes': all(c.message_index_offsets for c in summary.chunk_indexes),
            'schema_encodings': sorted({s.encoding for s in summary.schemas.values()}),
            'message_encodings': sorted({c.message_encoding for c in summary.channels.values()}),
            'channel_metadata_keys': sorted({k for c in summary.channels.values() for k in c.metadata}),
        }
        for schema, channel, message, ros_msg in reader.iter_decoded_messages(log_time_order=True):
            out.append({
                'topic': channel.topic,
                'type': schema.name,
                'log_time': message.log_time,
                'publish_time': message.publish_time,
                'msg': plain(ros_msg),
                'raw_hex': message.data.hex(),
            })
    return {'info': info, 'messages': out}


def main():
    mode, path = sys.argv[1], sys.argv[2]
    result = read_rosbags(path) if mode == 'rosbags' else read_mcap(path)
    json.dump(result, sys.stdout)


if __name__ == '__main__':
    main()
