#!/usr/bin/env python3
"""The reference tag pipeline that skytrack's accuracy is measured against.

usage: eval_reference.py [--corners CORNERS.jsonl] BAG CONFIG.yaml OUT_DIR

BAG: a rosbag2 directory or bare .mcap with the camera topics of CONFIG (the image topic raw, or
else its /compressed twin, decoded by cv2.imdecode inside the timed part) and the ground truth of
`skytrack synth`. For every image: AprilTag C library corners from pupil_apriltags (minus 0.5 px:
its pixel centres are at +0.5, OpenCV's at integers), cv2.undistortPoints (cv2.fisheye for the
equidistant model) to normalized coordinates, cv2.solvePnP(SOLVEPNP_IPPE_SQUARE) with K = I (OpenCV
returns the lower-reprojection-error of the two IPPE solutions), chained with the camera pose
of CONFIG and, for robots, their tag_to_robot. The detector uses CONFIG's tags parameters
(family, quad_decimate, quad_sigma, refine_edges, decode_sharpening, max_hamming), and keeps a
detection as skytrack's tag stage does: at most max_hamming bit errors and a decision margin of
at least tags.min_decision_margin (default 40), so the two are compared with the same filters.

--corners CORNERS.jsonl replaces pupil_apriltags by the detections of another build of the C
library (skytrack's own, written by `bench_tag_accuracy`): one JSON object per image,
{"stamp_ns": header stamp, "detections": [{"id", "hamming", "decision_margin", "corners":
[[x, y] x 4]}]}, corners in OpenCV pixels (centres at integers) in the C library's order. Every
image of BAG must have its line; the same filters apply. Everything after the corners (undistortion,
IPPE, the chaining) is unchanged, so the two reference runs differ only in the library build.

OUT_DIR (created; must not exist) becomes a rosbag2 directory (MCAP storage, rosbags writer)
holding /tf (tf2_msgs/TFMessage, parent `field`, children named as the skytrack contract names
them) plus /ground_truth/tf and /ground_truth/visibility copied from BAG, so `skytrack eval`
scores it exactly as it scores our output. Prints one summary line.
"""
import os
import sys
import time
from pathlib import Path

import cv2
import numpy as np
import pupil_apriltags
from ruamel.yaml import YAML
from rosbags.highlevel import AnyReader
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.typesys import Stores, get_typestore

GT_TOPICS = ('/ground_truth/tf', '/ground_truth/visibility')


def fail(msg):
    print(f'eval_reference: {msg}', file=sys.stderr)
    sys.exit(1)


def quat_to_matrix(q):
    x, y, z, w = q
    n = np.sqrt(x * x + y * y + z * z + w * w)
    if not np.isfinite(n) or n < 1e-9:
        fail(f'quaternion {q} is not a rotation')
    x, y, z, w = x / n, y / n, z / n, w / n
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
        [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
        [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
    ])


def matrix_to_quat(r):
    """x, y, z, w of a rotation matrix (Shepperd's method, stable for every angle)."""
    t = np.trace(r)
    if t > 0:
        s = np.sqrt(t + 1.0) * 2
        q = [(r[2, 1] - r[1, 2]) / s, (r[0, 2] - r[2, 0]) / s, (r[1, 0] - r[0, 1]) / s, 0.25 * s]
    elif r[0, 0] > r[1, 1] and r[0, 0] > r[2, 2]:
        s = np.sqrt(1.0 + r[0, 0] - r[1, 1] - r[2, 2]) * 2
        q = [0.25 * s, (r[0, 1] + r[1, 0]) / s, (r[0, 2] + r[2, 0]) / s, (r[2, 1] - r[1, 2]) / s]
    elif r[1, 1] > r[2, 2]:
        s = np.sqrt(1.0 + r[1, 1] - r[0, 0] - r[2, 2]) * 2
        q = [(r[0, 1] + r[1, 0]) / s, 0.25 * s, (r[1, 2] + r[2, 1]) / s, (r[0, 2] - r[2, 0]) / s]
    else:
        s = np.sqrt(1.0 + r[2, 2] - r[0, 0] - r[1, 1]) * 2
        q = [(r[0, 2] + r[2, 0]) / s, (r[1, 2] + r[2, 1]) / s, 0.25 * s, (r[1, 0] - r[0, 1]) / s]
    q = np.array(q)
    return q / np.linalg.norm(q)


def pose_matrix(p, where):
    if not isinstance(p, dict) or set(p) - {'translation', 'rotation'}:
        fail(f'{where}: expected {{translation, rotation}}, got {p!r}')
    m = np.eye(4)
    m[:3, :3] = quat_to_matrix(p.get('rotation', [0.0, 0.0, 0.0, 1.0]))
    m[:3, 3] = p.get('translation', [0.0, 0.0, 0.0])
    return m


def family_digits(family):
    if not family.startswith('tag'):
        fail(f'tags.family {family!r} is not an AprilTag family name')
    return family[3:]


def to_gray(msg):
    if hasattr(msg, 'format'):  # sensor_msgs/CompressedImage (JPEG or PNG), as image_transport sends
        img = cv2.imdecode(np.frombuffer(bytes(msg.data), dtype=np.uint8), cv2.IMREAD_GRAYSCALE)
        if img is None:
            fail(f'compressed image ({msg.format!r}, {len(msg.data)} bytes) does not decode')
        return img
    h, w, step, enc = msg.height, msg.width, msg.step, msg.encoding
    data = np.frombuffer(bytes(msg.data), dtype=np.uint8)
    channels = {'mono8': 1, 'bgr8': 3, 'rgb8': 3, 'bgra8': 4, 'rgba8': 4}
    if enc not in channels:
        fail(f'image encoding {enc!r} not supported by the reference (mono8, bgr8, rgb8, bgra8, rgba8)')
    c = channels[enc]
    if step < w * c or data.size < step * h:
        fail(f'image {w}x{h} {enc} with step {step} has only {data.size} bytes')
    img = data[: step * h].reshape(h, step)[:, : w * c].reshape(h, w, c)
    if c == 1:
        return np.ascontiguousarray(img[:, :, 0])
    code = {'bgr8': cv2.COLOR_BGR2GRAY, 'rgb8': cv2.COLOR_RGB2GRAY,
            'bgra8': cv2.COLOR_BGRA2GRAY, 'rgba8': cv2.COLOR_RGBA2GRAY}[enc]
    return cv2.cvtColor(np.ascontiguousarray(img), code)


def undistort(pixels, info):
    k = np.array(info.k, dtype=np.float64).reshape(3, 3)
    d = np.array(info.d, dtype=np.float64)
    pts = pixels.reshape(-1, 1, 2).astype(np.float64)
    model = info.distortion_model
    if model == 'equidistant':
        return cv2.fisheye.undistortPoints(pts, k, d[:4]).reshape(-1, 2)
    if model not in ('plumb_bob', 'rational_polynomial', ''):
        fail(f'distortion model {model!r} not supported by the reference')
    return cv2.undistortPoints(pts, k, d if d.size else None).reshape(-1, 2)


class Found:
    """One detection from a corners file, shaped as pupil_apriltags returns them."""

    def __init__(self, d, where):
        try:
            self.tag_id = int(d['id'])
            self.hamming = int(d['hamming'])
            self.decision_margin = float(d['decision_margin'])
            # Back to the C library's pixel convention (centres at +0.5), as pupil returns them.
            self.corners = np.asarray(d['corners'], dtype=np.float64).reshape(4, 2) + 0.5
        except (KeyError, TypeError, ValueError) as e:
            fail(f'{where}: bad detection {d!r}: {e}')


def load_corners(path):
    """stamp_ns -> [Found] of a corners file (see the module doc)."""
    import json
    by_stamp = {}
    try:
        lines = path.read_text().splitlines()
    except OSError as e:
        fail(f'cannot read {path}: {e}')
    for n, line in enumerate(lines, 1):
        if not line.strip():
            continue
        where = f'{path}:{n}'
        try:
            entry = json.loads(line)
            stamp = int(entry['stamp_ns'])
            dets = entry['detections']
        except (ValueError, KeyError, TypeError) as e:
            fail(f'{where}: expected {{"stamp_ns", "detections"}}: {e}')
        by_stamp[stamp] = [Found(d, where) for d in dets]
    return by_stamp


def main():
    args = sys.argv[1:]
    corners_file = None
    if len(args) >= 2 and args[0] == '--corners':
        corners_file, args = Path(args[1]), args[2:]
    if len(args) != 3:
        fail('usage: eval_reference.py [--corners CORNERS.jsonl] BAG CONFIG.yaml OUT_DIR')
    bag, config_path, out_dir = Path(args[0]), Path(args[1]), Path(args[2])
    given = load_corners(corners_file) if corners_file else None
    cfg = YAML(typ='safe').load(config_path.read_text())
    cam = cfg.get('camera', {})
    image_topic = cam.get('image_topic', '/camera/image_raw')
    info_topic = cam.get('info_topic', '/camera/camera_info')
    field_from_camera = pose_matrix(cam.get('pose_in_field', {'translation': [0, 0, 3.0], 'rotation': [1, 0, 0, 0]}),
                                    'camera.pose_in_field')
    tags = cfg.get('tags', {})
    family = tags.get('family', 'tag36h11')
    default_size = float(tags['size'])
    robots = {}
    for i, r in enumerate(cfg.get('robots') or []):
        if 'tag_id' not in r:
            fail(f'robots[{i}]: the reference handles single-tag robots (name, tag_id) only')
        robots[int(r['tag_id'])] = (
            r['name'], float(r.get('size', default_size)),
            pose_matrix(r.get('tag_to_robot', {}), f'robots[{i}].tag_to_robot'))
    detector = pupil_apriltags.Detector(
        families=family,
        nthreads=1,
        quad_decimate=float(tags.get('quad_decimate', 2.0)),
        quad_sigma=float(tags.get('quad_sigma', 0.0)),
        refine_edges=int(bool(tags.get('refine_edges', True))),
        decode_sharpening=float(tags.get('decode_sharpening', 0.25)),
    )
    max_hamming = int(tags.get('max_hamming', 1))
    # The same filters as skytrack's tag stage (like for like): bit errors and decision margin.
    min_margin = float(tags.get('min_decision_margin', 40.0))
    digits = family_digits(family)

    store = get_typestore(Stores.ROS2_JAZZY)
    TFMessage = store.types['tf2_msgs/msg/TFMessage']
    TransformStamped = store.types['geometry_msgs/msg/TransformStamped']
    Transform = store.types['geometry_msgs/msg/Transform']
    Vector3 = store.types['geometry_msgs/msg/Vector3']
    Quaternion = store.types['geometry_msgs/msg/Quaternion']
    Header = store.types['std_msgs/msg/Header']

    frames = detections = 0
    seconds = 0.0
    info = None
    with AnyReader([bag], default_typestore=store) as reader, \
            Writer(out_dir, version=9, storage_plugin=StoragePlugin.MCAP) as writer:
        conns = [c for c in reader.connections if c.topic in (image_topic, info_topic) + GT_TOPICS]
        compressed = image_topic + '/compressed'
        if not any(c.topic == image_topic for c in conns) and any(
                c.topic == compressed for c in reader.connections):
            image_topic = compressed
            conns = [c for c in reader.connections if c.topic in (image_topic, info_topic) + GT_TOPICS]
        if not any(c.topic == image_topic for c in conns):
            fail(f'{bag} has no {image_topic}; topics: {sorted({c.topic for c in reader.connections})}')
        out_conns = {}
        for c in conns:
            if c.topic in GT_TOPICS and c.topic not in out_conns:
                out_conns[c.topic] = writer.add_connection(c.topic, c.msgtype, typestore=store)
        tf_conn = writer.add_connection('/tf', 'tf2_msgs/msg/TFMessage', typestore=store)
        for conn, t, raw in reader.messages(connections=conns):
            if conn.topic in GT_TOPICS:
                writer.write(out_conns[conn.topic], t, raw)
                continue
            msg = reader.deserialize(raw, conn.msgtype)
            if conn.topic == info_topic:
                info = msg
                continue
            if info is None:
                fail(f'image at {t} before any CameraInfo on {info_topic}')
            start = time.perf_counter()
            if given is None:
                found = detector.detect(to_gray(msg))
            else:
                stamp = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
                if stamp not in given:
                    fail(f'{corners_file} has no line for the image stamped {stamp} ns')
                found = given[stamp]
            transforms = []
            for d in found:
                if d.hamming > max_hamming or d.decision_margin < min_margin:
                    continue
                if d.tag_id in robots:
                    name, size, tag_to_robot = robots[d.tag_id]
                else:
                    name, size, tag_to_robot = f'tag{digits}:{d.tag_id}', default_size, None
                corners = np.asarray(d.corners, dtype=np.float64) - 0.5
                normalized = undistort(corners, info)
                h = size / 2
                obj = np.array([[-h, h, 0], [h, h, 0], [h, -h, 0], [-h, -h, 0]], dtype=np.float64)
                pts = normalized[[3, 2, 1, 0]].reshape(-1, 1, 2)
                ok, rvec, tvec = cv2.solvePnP(obj, pts, np.eye(3), None, flags=cv2.SOLVEPNP_IPPE_SQUARE)
                if not ok:
                    continue
                camera_from_tag = np.eye(4)
                camera_from_tag[:3, :3], _ = cv2.Rodrigues(rvec)
                camera_from_tag[:3, 3] = tvec.reshape(3)
                field_from_object = field_from_camera @ camera_from_tag
                if tag_to_robot is not None:
                    field_from_object = field_from_object @ tag_to_robot
                q = matrix_to_quat(field_from_object[:3, :3])
                p = field_from_object[:3, 3]
                transforms.append(TransformStamped(
                    header=Header(stamp=msg.header.stamp, frame_id='field'),
                    child_frame_id=name,
                    transform=Transform(
                        translation=Vector3(x=float(p[0]), y=float(p[1]), z=float(p[2])),
                        rotation=Quaternion(x=float(q[0]), y=float(q[1]), z=float(q[2]), w=float(q[3]))),
                ))
            seconds += time.perf_counter() - start
            detections += len(transforms)
            frames += 1
            writer.write(tf_conn, t, store.serialize_cdr(TFMessage(transforms=transforms), 'tf2_msgs/msg/TFMessage'))
    if frames == 0:
        fail(f'no images on {image_topic} in {bag}')
    # bench_pipeline parses this line; the corners' source goes on a line of its own.
    print(f'reference: {frames} frames, {detections} poses, {seconds / frames * 1000:.1f} ms/frame -> {out_dir}')
    if given is not None:
        print(f'reference corners: {corners_file} (detection time not included above)')
    sys.stdout.flush()
    # pupil_apriltags 1.0.4 corrupts the heap when a tag16h5 detector is freed ("malloc():
    # mismatching next->prev_size" at exit); everything is written and closed by now.
    os._exit(0)


if __name__ == '__main__':
    main()
