"""Reference pipeline for skytrack-bench's bench_tags_speed: pupil_apriltags corners,
cv2.undistortPoints, cv2.solvePnP(SOLVEPNP_IPPE_SQUARE), per frame, over the cached PGM frames.

Usage: bench_tags_ref.py DIR FRAMES DECIMATE THREADS SIZE fx fy cx cy k1 k2 p1 p2 k3
Prints one line:
  ref <decimate> <threads> <detect ms median> <pipeline ms median> <pipeline cpu ms mean> <tags mean>
"detect" is pupil_apriltags' detect() alone; "pipeline" adds undistortion and pose of every tag.
The frames are read before timing; cpu is this process's CPU time (all threads) per frame.
"""
import os
import sys
import time

import cv2
import numpy as np
import pupil_apriltags


def main():
    d, frames, decimate, threads, size = sys.argv[1], int(sys.argv[2]), float(sys.argv[3]), int(sys.argv[4]), float(sys.argv[5])
    fx, fy, cx, cy, k1, k2, p1, p2, k3 = (float(v) for v in sys.argv[6:15])
    K = np.array([[fx, 0, cx], [0, fy, cy], [0, 0, 1]], dtype=np.float64)
    D = np.array([k1, k2, p1, p2, k3], dtype=np.float64)
    images = []
    for i in range(frames):
        path = os.path.join(d, f"frame_{i:03}.pgm")
        img = cv2.imread(path, cv2.IMREAD_UNCHANGED)
        if img is None:
            sys.exit(f"cannot read {path}")
        images.append(img)
    det = pupil_apriltags.Detector(families="tag25h9", nthreads=threads, quad_decimate=decimate,
                                   quad_sigma=0.0, refine_edges=1, decode_sharpening=0.25)
    h = size / 2
    # OpenCV's IPPE_SQUARE order; pupil's corners (C order) map onto it as indices 3, 2, 1, 0.
    obj = np.array([[-h, h, 0], [h, h, 0], [h, -h, 0], [-h, -h, 0]], dtype=np.float64)
    detect_ms, pipe_ms, cpu_ms, tags = [], [], [], []
    for img in images:
        c0 = time.process_time()
        t0 = time.perf_counter()
        dets = det.detect(img)
        t1 = time.perf_counter()
        n = 0
        for dt in dets:
            if dt.decision_margin < 40:
                continue
            # pupil_apriltags puts pixel centres at +0.5 (the C convention); OpenCV at integers.
            px = (np.asarray(dt.corners, dtype=np.float64)[[3, 2, 1, 0]] - 0.5).reshape(-1, 1, 2)
            norm = cv2.undistortPoints(px, K, D)
            ok, rvec, tvec = cv2.solvePnP(obj, norm, np.eye(3), None, flags=cv2.SOLVEPNP_IPPE_SQUARE)
            n += int(ok)
        t2 = time.perf_counter()
        cpu_ms.append((time.process_time() - c0) * 1000)
        detect_ms.append((t1 - t0) * 1000)
        pipe_ms.append((t2 - t0) * 1000)
        tags.append(n)
    detect_ms.sort()
    pipe_ms.sort()
    m = len(images) // 2
    print(f"ref {decimate:g} {threads} {detect_ms[m]:.2f} {pipe_ms[m]:.2f} "
          f"{sum(cpu_ms) / len(cpu_ms):.2f} {sum(tags) / len(tags):.2f}")


if __name__ == "__main__":
    main()
