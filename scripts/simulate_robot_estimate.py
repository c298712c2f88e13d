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
  covariance  with --covariance K, PoseWithCovarianceStamped instead, stating K times the
            injected noise (x, y, yaw) as its covariance, for `skytrack compare`'s NEES

With --balls TOPIC it also writes the robot's ball estimates, for `skytrack compare`'s ball
scoring against skytrack's /balls:

  balls     at every stamp of the truth's balls (`field -> ball_N` in /ground_truth/tf, the
            camera's frames) plus --latency, one message (soccer_vision_3d_msgs/msg/BallArray,
            or one geometry_msgs/msg/PointStamped per ball with --ball-type PointStamped) in
            --ball-frame (default base_footprint): each ball's true position plus Gaussian noise
            (--ball-noise metres per axis, x and y), placed by the robot's own pose belief, so
            it resolves in `field` through the bag's /tf (below) and `field -> map`
            (--map-offset, compare's --fixed-tf) to the noisy position: its error is the ball
            noise alone, not the localization's. Stamps outside the poses' span are skipped.
  /tf       the robot's pose estimate as `FRAME -> BALL_FRAME` (map -> base_footprint), the
            poses of the pose topic at their stamps
  misses    --ball-miss N balls left out of their messages (N distinct ones, drawn by the seed)
  false     --ball-false N balls reported where there is none (in N distinct messages, 1.5 m
            or more from every true ball, on a 9 x 6 m field)

Deterministic for a --seed. Prints what it wrote as one JSON object on stdout (the flipped poses'
count, the offset and the stamps), so a test can check `skytrack compare` against it.

usage: simulate_robot_estimate.py BAG OUT [--robot robot_1] [--topic /robot_1/pose] [--frame map]
           [--rate 30] [--noise-pos 0.01] [--noise-yaw-deg 1.0] [--latency 0.05]
           [--map-offset X Y YAW_DEG] [--flip FROM TO] [--phase S] [--seed 1] [--covariance K]
           [--balls TOPIC [--ball-type BallArray|PointStamped] [--ball-frame base_footprint]
            [--ball-noise 0.02] [--ball-miss N] [--ball-false N]]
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
    p.add_argument('--covariance', type=float, default=None, metavar='K',
                   help='write PoseWithCovarianceStamped stating K times the injected noise as its '
                        'covariance (1: honest, 0.5: overconfident); default: PoseStamped')
    p.add_argument('--balls', default=None, metavar='TOPIC',
                   help="also write the robot's ball estimates on TOPIC, and its pose on /tf "
                        "(default: no balls)")
    p.add_argument('--ball-type', choices=['BallArray', 'PointStamped'], default='BallArray',
                   help='soccer_vision_3d_msgs/msg/BallArray (default) or one '
                        'geometry_msgs/msg/PointStamped per ball')
    p.add_argument('--ball-frame', default='base_footprint',
                   help="the balls' frame, the robot's body; /tf holds FRAME -> BALL_FRAME "
                        "(default base_footprint)")
    p.add_argument('--ball-noise', type=float, default=0.02,
                   help='Gaussian ball position noise, m, standard deviation per axis x and y '
                        '(default 0.02)')
    p.add_argument('--ball-miss', type=int, default=0,
                   help='balls left out of their messages (default 0)')
    p.add_argument('--ball-false', type=int, default=0,
                   help='false balls reported, in as many messages (default 0)')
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


def read_ball_truth(bag):
    """{stamp ns: [(name, position)]} of every `field -> ball_N` in /ground_truth/tf."""
    rows = {}
    with AnyReader([Path(bag)], default_typestore=get_typestore(Stores.ROS2_JAZZY)) as reader:
        conns = [c for c in reader.connections if c.topic == GROUND_TRUTH]
        for conn, _, raw in reader.messages(connections=conns):
            for tr in reader.deserialize(raw, conn.msgtype).transforms:
                if not tr.child_frame_id.startswith('ball_') or tr.header.frame_id != 'field':
                    continue
                t = tr.transform.translation
                ns = tr.header.stamp.sec * 1_000_000_000 + tr.header.stamp.nanosec
                rows.setdefault(ns, []).append((tr.child_frame_id, np.array([t.x, t.y, t.z])))
    if not rows:
        sys.exit(f'{bag}: {GROUND_TRUTH} has no field -> ball_N transform')
    return rows


BALL_MSGS = {
    'soccer_vision_attribute_msgs/msg/Confidence': 'float32 CONFIDENCE_UNKNOWN=-1.0\nfloat32 confidence\n',
    'soccer_vision_3d_msgs/msg/Ball':
        'geometry_msgs/Point center\nsoccer_vision_attribute_msgs/Confidence confidence\n',
    'soccer_vision_3d_msgs/msg/BallArray': 'std_msgs/Header header\nsoccer_vision_3d_msgs/Ball[] balls\n',
}


def quat_rotate(q, v):
    """`v` rotated by the unit quaternion `q` (x, y, z, w)."""
    p = quat_mul(quat_mul(q, np.array([v[0], v[1], v[2], 0.0])), q * np.array([-1, -1, -1, 1]))
    return p[:3]


def simulate_balls(a, rng, poses, myaw, mx, my):
    """The ball messages: [(stamp ns, [position in BALL_FRAME])], and what was injected."""
    truth = read_ball_truth(a.bag)
    latency_ns = round(a.latency * 1e9)
    pose_ns = np.array([ns for ns, _, _ in poses], dtype=np.int64)
    pose_pos = np.array([p for _, p, _ in poses])
    pose_quat = np.array([q for _, _, q in poses])
    msgs = []
    skipped = 0
    for t in sorted(truth):
        ts = t + latency_ns
        if len(poses) < 2 or ts < pose_ns[0] or ts > pose_ns[-1]:
            skipped += 1
            continue
        balls = [p + np.array([rng.normal(0.0, a.ball_noise), rng.normal(0.0, a.ball_noise), 0.0])
                 for _, p in sorted(truth[t], key=lambda x: x[0])]
        msgs.append([ts, balls, [p for _, p in sorted(truth[t], key=lambda x: x[0])]])
    # injected misses and false reports, drawn after the noise
    slots = [(i, j) for i, m in enumerate(msgs) for j in range(len(m[1]))]
    n_miss = min(a.ball_miss, len(slots))
    missed = sorted((slots[k] for k in rng.choice(len(slots), size=n_miss, replace=False)),
                    reverse=True) if n_miss else []
    for i, j in missed:
        del msgs[i][1][j]
    n_false = min(a.ball_false, len(msgs))
    false_at = sorted(int(k) for k in rng.choice(len(msgs), size=n_false, replace=False)) if n_false else []
    for i in false_at:
        while True:
            f = np.array([rng.uniform(-4.5, 4.5), rng.uniform(-3.0, 3.0), 0.0])
            if all(math.hypot(*(f - p)[:2]) >= 1.5 for p in msgs[i][2]):
                break
        msgs[i][1].append(f)
    out = []
    for ts, balls, _ in msgs:
        # the robot's belief at ts, as compare interpolates /tf: map_from_base
        p, q = interpolate(pose_ns, pose_pos, pose_quat, ts)
        q_inv = q * np.array([-1, -1, -1, 1])
        in_base = []
        for b in balls:
            b_map = rotate_z(-myaw, b - np.array([mx, my, 0.0]))
            in_base.append(quat_rotate(q_inv, b_map - p))
        out.append((ts, in_base))
    info = {
        'topic': a.balls,
        'type': a.ball_type,
        'frame': a.ball_frame,
        'tf': f'/tf {a.frame} -> {a.ball_frame}',
        'messages': len(out),
        'skipped_messages_outside_poses': skipped,
        'truth_balls': sum(len(m[2]) for m in msgs),
        'reported': sum(len(b) for _, b in out),
        'noise_m': a.ball_noise,
        'misses': n_miss,
        'missed_stamps_s': sorted(round(msgs[i][0] / 1e9, 9) for i, _ in missed),
        'false_reports': n_false,
        'false_stamps_s': [round(msgs[i][0] / 1e9, 9) for i in false_at],
    }
    return out, info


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

    ball_msgs, ball_info = (simulate_balls(a, rng, poses, myaw, mx, my) if a.balls
                            else (None, None))
    ts = get_typestore(Stores.ROS2_JAZZY)
    if a.balls and a.ball_type == 'BallArray':
        from rosbags.typesys import get_types_from_msg
        for name, text in BALL_MSGS.items():
            ts.register(get_types_from_msg(text, name))
    T = ts.types

    def header(ns, frame):
        return T['std_msgs/msg/Header'](
            stamp=T['builtin_interfaces/msg/Time'](sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000),
            frame_id=frame)

    out = Path(a.out)
    with Writer(out, version=9, storage_plugin=StoragePlugin.MCAP) as writer:
        if a.balls:
            write_balls(a, writer, ts, T, header, poses, ball_msgs)
        msgtype = ('geometry_msgs/msg/PoseWithCovarianceStamped' if a.covariance is not None
                   else 'geometry_msgs/msg/PoseStamped')
        conn = writer.add_connection(a.topic, msgtype, typestore=ts)
        for ns, p, q in poses:
            pose = T['geometry_msgs/msg/Pose'](
                position=T['geometry_msgs/msg/Point'](x=float(p[0]), y=float(p[1]), z=float(p[2])),
                orientation=T['geometry_msgs/msg/Quaternion'](
                    x=float(q[0]), y=float(q[1]), z=float(q[2]), w=float(q[3])))
            hdr = T['std_msgs/msg/Header'](
                stamp=T['builtin_interfaces/msg/Time'](sec=ns // 1_000_000_000,
                                                       nanosec=ns % 1_000_000_000),
                frame_id=a.frame)
            if a.covariance is not None:
                msg = T[msgtype](header=hdr, pose=T['geometry_msgs/msg/PoseWithCovariance'](
                    pose=pose, covariance=stated_covariance(a)))
            else:
                msg = T[msgtype](header=hdr, pose=pose)
            writer.write(conn, ns, ts.serialize_cdr(msg, msgtype))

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
        **({'balls': ball_info} if a.balls else {}),
    }, indent=2))


def stated_covariance(a):
    """The 6x6 covariance the robot states, row-major: the injected noise times --covariance
    (1: honest; below 1: overconfident) in x, y and yaw; z, roll and pitch 1e-6 (held)."""
    k = a.covariance
    c = np.zeros(36)
    c[0] = c[7] = (k * a.noise_pos) ** 2
    c[14] = c[21] = c[28] = 1e-6
    c[35] = (k * math.radians(a.noise_yaw_deg)) ** 2
    return c


def write_balls(a, writer, ts, T, header, poses, ball_msgs):
    """/tf FRAME -> BALL_FRAME at the poses' stamps, and the ball messages."""
    tf_conn = writer.add_connection('/tf', 'tf2_msgs/msg/TFMessage', typestore=ts)
    for ns, p, q in poses:
        tr = T['geometry_msgs/msg/TransformStamped'](
            header=header(ns, a.frame), child_frame_id=a.ball_frame,
            transform=T['geometry_msgs/msg/Transform'](
                translation=T['geometry_msgs/msg/Vector3'](x=float(p[0]), y=float(p[1]), z=float(p[2])),
                rotation=T['geometry_msgs/msg/Quaternion'](
                    x=float(q[0]), y=float(q[1]), z=float(q[2]), w=float(q[3]))))
        msg = T['tf2_msgs/msg/TFMessage'](transforms=[tr])
        writer.write(tf_conn, ns, ts.serialize_cdr(msg, 'tf2_msgs/msg/TFMessage'))
    point = lambda b: T['geometry_msgs/msg/Point'](x=float(b[0]), y=float(b[1]), z=float(b[2]))
    if a.ball_type == 'BallArray':
        name = 'soccer_vision_3d_msgs/msg/BallArray'
        conn = writer.add_connection(a.balls, name, typestore=ts)
        for ns, balls in ball_msgs:
            msg = T[name](header=header(ns, a.ball_frame), balls=[
                T['soccer_vision_3d_msgs/msg/Ball'](
                    center=point(b),
                    confidence=T['soccer_vision_attribute_msgs/msg/Confidence'](confidence=1.0))
                for b in balls])
            writer.write(conn, ns, ts.serialize_cdr(msg, name))
    else:
        name = 'geometry_msgs/msg/PointStamped'
        conn = writer.add_connection(a.balls, name, typestore=ts)
        for ns, balls in ball_msgs:
            for b in balls:
                msg = T[name](header=header(ns, a.ball_frame), point=point(b))
                writer.write(conn, ns, ts.serialize_cdr(msg, name))


if __name__ == '__main__':
    main(sys.argv[1:])
