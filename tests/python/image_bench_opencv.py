"""Times OpenCV on the frames skytrack-image's bench_decode wrote, same machine, same run.

Usage: image_bench_opencv.py DIR WIDTH HEIGHT ITERATIONS
Prints one line per case: `NAME MS_ONE_THREAD MS_ALL_THREADS` (fastest frame, in ms: on a shared
machine other processes only add time, so the minimum is the reproducible statistic).
"""
import os
import sys
import time

import cv2
import numpy as np


def min_ms(f, iterations):
    for _ in range(3):
        f()
    times = []
    for _ in range(iterations):
        t = time.perf_counter()
        f()
        times.append((time.perf_counter() - t) * 1e3)
    return min(times)


def main():
    if len(sys.argv) != 5:
        raise SystemExit(__doc__)
    d, w, h, n = sys.argv[1], int(sys.argv[2]), int(sys.argv[3]), int(sys.argv[4])

    def load(name):
        with open(os.path.join(d, name), "rb") as f:
            return f.read()

    bayer = np.frombuffer(load("bayer_rggb8.bin"), np.uint8).reshape(h, w)
    bgr = np.frombuffer(load("bgr8.bin"), np.uint8).reshape(h, w, 3)
    uyvy = np.frombuffer(load("yuv422.bin"), np.uint8).reshape(h, w, 2)
    jpeg = np.frombuffer(load("frame.jpg"), np.uint8)
    # ROS bayer_rggb8 is OpenCV's COLOR_BayerRGGB2BGR (the legacy name of the same code is BayerBG2BGR).
    cases = {
        "bayer_rggb8->bgr8": lambda: cv2.cvtColor(bayer, cv2.COLOR_BayerRGGB2BGR),
        "bayer_rggb8->mono8": lambda: cv2.cvtColor(bayer, cv2.COLOR_BayerRGGB2GRAY),
        "bgr8->mono8": lambda: cv2.cvtColor(bgr, cv2.COLOR_BGR2GRAY),
        "yuv422->bgr8": lambda: cv2.cvtColor(uyvy, cv2.COLOR_YUV2BGR_UYVY),
        "jpeg->bgr8": lambda: cv2.imdecode(jpeg, cv2.IMREAD_COLOR),
    }
    default_threads = cv2.getNumThreads()
    print(f"opencv {cv2.__version__} threads {default_threads}")
    for name, f in cases.items():
        cv2.setNumThreads(1)
        one = min_ms(f, n)
        cv2.setNumThreads(default_threads)
        allt = min_ms(f, n)
        print(f"{name} {one:.3f} {allt:.3f}")


if __name__ == "__main__":
    main()
