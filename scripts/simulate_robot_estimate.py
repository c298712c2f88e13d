#!/usr/bin/env python3
"""Simulates a robot's own localization from a synthetic bag's ground truth, for `skytrack compare`.

Reads ROBOT's poses from BAG's /ground_truth/tf (tf2_msgs/TFMessage, parent `field`, as
`skytrack synth` writes them), and writes OUT, a rosbag2 bag (MCAP storage) with one
geometry_msgs/msg/PoseStamped topic (default /ROBOT/pose) in frame `map`, as the robot would
record it:

  rate      the robot's own rate (Hz): the truth interpolated (position lerp, rotation slerp) at
            t0 + phase, t0 + phase + 1/rate, ... within the truth's time span (t0 its first
            stamp; the phase, by default drawn from the seed, keeps the robot's clock off the
            camera's frames)
  noise     Gaussian position noise, --noise-pos metres (standard deviation per axis, x and y),
            and yaw noise, --noise-yaw-deg degrees (about the robot's z)
  flip      within --flip FROM TO (seconds after the truth's first stamp, on the truth's clock),
            the pose mirrored about the field centre (a rotation of pi about the field's z)
  map       the pose expressed in `map`, which lies at --map-offset X Y YAW_DEG in `field`
            (`field -> map`): estimate = inverse(field_from_map) * pose
  latency   the pose of time t stamped t + --latency seconds (header stamp and log time)

Deterministic for a --seed. Prints what it wrote as one JSON object on stdout (the flipped poses'
count, the offset and the stamps), so a test can check `skytrack compare` against it.

usage: simulate_robot_estimate.py BAG OUT [--robot robot_1] [--topic /robot_1/pose] [--frame map]
           [--rate 30] [--noise-pos 0.01] [--noise-yaw-deg 1.0] [--latency 0.05]
           [--map-offset X Y YAW_DEG] [--flip FROM TO] [--phase S] [--seed 1]
"""
import argparse
import json
import math
import sys
from pathlib import Path

import numpy as np
from rosbags.highlevel import AnyReader
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.typesys import Stores, get_typestore

GROUND_TRUTH = '/ground_truth/tf'


def parse_args(argv):
    p = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    p.add_argument('bag', help='synthetic bag (rosbag2 directory or .mcap) with /ground_truth/tf')
    p.add_argument('out', help='rosbag2 directory to write (must not exist)')
    p.add_argument('--robot', default='robot_1', help='child frame in /ground_truth/tf (default robot_1)')
    p.add_argument('--topic', default=None, help='PoseStamped topic to write (default /ROBOT/pose)')
    p.add_argument('--frame', default='map', help='header.frame_id of the poses (default map)')
    p.add_argument('--rate', type=float, default=30.0, help="the robot's rate, Hz (default 30)")
    p.add_argument('--noise-pos', type=float, default=0.01,
                   help='Gaussian position noise, m, standard deviation per axis x and y (default 0.01)')
    p.add_argument('--noise-yaw-deg', type=float, default=1.0,
                   help='Gaussian yaw noise, degrees, standard deviation (default 1.0)')
    p.add_argument('--latency', type=float, default=0.05,
                   help='the pose of time t is stamped t + LATENCY, seconds (default 0.05)')
    p.add_argument('--map-offset', type=float, nargs=3, default=[0.0, 0.0, 0.0],
                   metavar=('X', 'Y', 'YAW_DEG'),
                   help='pose of map in field (field -> map): metres, metres, degrees (default 0 0 0)')
    p.add_argument('--flip', type=float, nargs=2, default=None, metavar=('FROM', 'TO'),
                   help="mirror the poses about the field centre for truth times in [FROM, TO) "
                        "seconds after the truth's first stamp (default: no flip)")
    p.add_argument('--phase', type=float, default=None,
                   help="the first pose's time after the truth's first stamp, seconds (default: drawn "
                        "from the seed in [0, 1/RATE): the robot's clock is not the camera's)")
    p.add_argument('--seed', type=int, default=1, help='noise seed (default 1)')
    a = p.parse_args(argv)
    if a.topic is None:
        a.topic = f'/{a.robot}/pose'
    if a.rate <= 0:
        p.error('--rate must be positive')
    return a


def quat_mul(a, b):
    """Hamilton product of quaternions (x, y, z, w)."""
    ax, ay, az, aw = a
    bx, by, bz, bw = b
    return np.array([
        aw * bx + ax * bw + ay * bz - az * by,
        aw * by - ax * bz + ay * bw + az * bx,
        aw * bz + ax * by - ay * bx + az * bw,
        aw * bw - ax * bx - ay * by - az * bz,
    ])


def quat_z(angle):
    """Rotation by `angle` (rad) about z, as a quaternion (x, y, z, w)."""
    return np.array([0.0, 0.0, math.sin(angle / 2), math.cos(angle / 2)])


def rotate_z(angle, v):
    c, s = math.cos(angle), math.sin(angle)
    return np.array([c * v[0] - s * v[1], s * v[0] + c * v[1], v[2]])


def slerp(a, b, u):
    d = float(np.dot(a, b))
    if d < 0:
        b, d = -b, -d
    if d > 0.9995:
        q = a + u * (b - a)
        return q / np.linalg.norm(q)
    th = math.acos(min(d, 1.0))
    q = (math.sin((1 - u) * th) * a + math.sin(u * th) * b) / math.sin(th)
    return q / np.linalg.norm(q)


def read_truth(bag, robot):
    """(stamps in ns, positions N x 3, quaternions N x 4) of `field -> robot`, sorted by stamp."""
    rows = {}
    with AnyReader([Path(bag)], default_typestore=get_typestore(Stores.ROS2_JAZZY)) as reader:
        conns = [c for c in reader.connections if c.topic == GROUND_TRUTH]
        if not conns:
            sys.exit(f'{bag}: no {GROUND_TRUTH} topic')
        for conn, _, raw in reader.messages(connections=conns):
            for tr in reader.deserialize(raw, conn.msgtype).transforms:
                if tr.child_frame_id != robot or tr.header.frame_id != 'field':
                    continue
                t, r = tr.transform.translation, tr.transform.rotation
                ns = tr.header.stamp.sec * 1_000_000_000 + tr.header.stamp.nanosec
                rows[ns] = ([t.x, t.y, t.z], [r.x, r.y, r.z, r.w])
    if len(rows) < 2:
        sys.exit(f'{bag}: {GROUND_TRUTH} has {len(rows)} poses of field -> {robot}; need 2')
    stamps = sorted(rows)
    return (np.array(stamps, dtype=np.int64),
            np.array([rows[s][0] for s in stamps]),
            np.array([rows[s][1] for s in stamps]))


def interpolate(stamps, pos, quat, t):
    """The truth at `t` ns (within the span): position lerp, rotation slerp."""
    i = int(np.searchsorted(stamps, t, side='right')) - 1
    i = min(max(i, 0), len(stamps) - 2)
    u = (t - stamps[i]) / (stamps[i + 1] - stamps[i])
    return pos[i] + u * (pos[i + 1] - pos[i]), slerp(quat[i], quat[i + 1], u)


def main(argv):
    a = parse_args(argv)
    stamps, pos, quat = read_truth(a.bag, a.robot)
    rng = np.random.default_rng(a.seed)
    mx, my, myaw = a.map_offset[0], a.map_offset[1], math.radians(a.map_offset[2])
    # map_from_field = inverse(field_from_map): p_map = Rz(-yaw) (p_field - t)
    latency_ns = round(a.latency * 1e9)
    step_ns = 1e9 / a.rate
    phase = rng.uniform(0.0, 1.0 / a.rate) if a.phase is None else a.phase
    t0, t1 = int(stamps[0]), int(stamps[-1])
    start = t0 + round(phase * 1e9)

    poses = []
    flipped = 0
    flipped_stamps = []
    near_centre = 0
    k = 0
    while True:
        t = start + round(k * step_ns)
        if t > t1:
            break
        k += 1
        p, q = interpolate(stamps, pos, quat, t)
        p = p + np.array([rng.normal(0.0, a.noise_pos), rng.normal(0.0, a.noise_pos), 0.0])
        q = quat_mul(q, quat_z(math.radians(rng.normal(0.0, a.noise_yaw_deg))))
        rel = (t - t0) / 1e9
        if a.flip is not None and a.flip[0] <= rel < a.flip[1]:
            p, q = rotate_z(math.pi, p), quat_mul(quat_z(math.pi), q)
            flipped += 1
            flipped_stamps.append(round((t + latency_ns) / 1e9, 9))
            # skytrack compare cannot tell a flip within 0.3 m of the centre (its default)
            near_centre += math.hypot(p[0], p[1]) < 0.3
        p_map = rotate_z(-myaw, p - np.array([mx, my, 0.0]))
        q_map = quat_mul(quat_z(-myaw), q)
        poses.append((t + latency_ns, p_map, q_map / np.linalg.norm(q_map)))

    ts = get_typestore(Stores.ROS2_JAZZY)
    T = ts.types
    out = Path(a.out)
    with Writer(out, version=9, storage_plugin=StoragePlugin.MCAP) as writer:
        conn = writer.add_connection(a.topic, 'geometry_msgs/msg/PoseStamped', typestore=ts)
        for ns, p, q in poses:
            msg = T['geometry_msgs/msg/PoseStamped'](
                header=T['std_msgs/msg/Header'](
                    stamp=T['builtin_interfaces/msg/Time'](sec=ns // 1_000_000_000,
                                                           nanosec=ns % 1_000_000_000),
                    frame_id=a.frame),
                pose=T['geometry_msgs/msg/Pose'](
                    position=T['geometry_msgs/msg/Point'](x=float(p[0]), y=float(p[1]), z=float(p[2])),
                    orientation=T['geometry_msgs/msg/Quaternion'](
                        x=float(q[0]), y=float(q[1]), z=float(q[2]), w=float(q[3]))))
            writer.write(conn, ns, ts.serialize_cdr(msg, 'geometry_msgs/msg/PoseStamped'))

    print(json.dumps({
        'bag': str(out),
        'topic': a.topic,
        'frame': a.frame,
        'robot': a.robot,
        'poses': len(poses),
        'rate_hz': a.rate,
        'phase_s': phase,
        'first_stamp_s': poses[0][0] / 1e9,
        'last_stamp_s': poses[-1][0] / 1e9,
        'latency_s': a.latency,
        'noise_pos_m': a.noise_pos,
        'noise_yaw_deg': a.noise_yaw_deg,
        'map_offset': {'x': mx, 'y': my, 'yaw_deg': a.map_offset[2]},
        'flip_window_s': a.flip,
        'flipped': flipped,
        'flipped_stamps_s': flipped_stamps,
        'flipped_within_0_3_m_of_centre': near_centre,
        'seed': a.seed,
    }, indent=2))


if __name__ == '__main__':
    main(sys.argv[1:])
