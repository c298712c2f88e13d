"""OpenCV side of skytrack-undistort's remap benchmark (crates/skytrack-undistort/examples/bench_remap.rs).

usage: camera_remap_bench.py WORKDIR WIDTH HEIGHT ITERATIONS

Reads WORKDIR/map_x.f32, map_y.f32 (float32 maps, the same ones the Rust side tabulates) and
frame_<enc>.u8 for enc in mono8, bgr8; converts the maps to fixed point with cv2.convertMaps
(CV_16SC2 + interpolation table), times cv2.remap(INTER_LINEAR, BORDER_CONSTANT 0) with one
thread and with OpenCV's default thread count, writes out_<enc>.u8 and prints one line per run:
  opencv <enc> threads=<n> median_ms=<m> min_ms=<m>
"""
import sys
import time
from pathlib import Path

import cv2
import numpy as np

work = Path(sys.argv[1])
w, h, iterations = int(sys.argv[2]), int(sys.argv[3]), int(sys.argv[4])
map_x = np.fromfile(work / "map_x.f32", np.float32).reshape(h, w)
map_y = np.fromfile(work / "map_y.f32", np.float32).reshape(h, w)
fixed_xy, fixed_frac = cv2.convertMaps(map_x, map_y, cv2.CV_16SC2)
default_threads = cv2.getNumThreads()

for enc, channels in (("mono8", 1), ("bgr8", 3)):
    frame = np.fromfile(work / f"frame_{enc}.u8", np.uint8)
    frame = frame.reshape(h, w) if channels == 1 else frame.reshape(h, w, 3)
    out = None
    for threads in (1, default_threads):
        cv2.setNumThreads(threads)
        times = []
        for _ in range(iterations):
            t0 = time.perf_counter()
            out = cv2.remap(frame, fixed_xy, fixed_frac, cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT, borderValue=0)
            times.append((time.perf_counter() - t0) * 1e3)
        print(f"opencv {enc} threads={threads} median_ms={np.median(times):.3f} min_ms={min(times):.3f}")
    out.tofile(work / f"out_{enc}.u8")
print(f"opencv version {cv2.__version__}")
