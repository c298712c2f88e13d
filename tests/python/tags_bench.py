"""Reference timing for skytrack-tags' bench: pupil_apriltags (the C library's Python binding,
an older bundled C version) on the same image. Usage: tags_bench.py IMAGE.pgm FAMILY DECIMATE REPEATS
Prints "pupil_apriltags <decimate> <median ms> <detections>".
"""
import sys
import time

import cv2
import pupil_apriltags


def main():
    path, family, decimate, repeats = sys.argv[1], sys.argv[2], float(sys.argv[3]), int(sys.argv[4])
    img = cv2.imread(path, cv2.IMREAD_UNCHANGED)
    det = pupil_apriltags.Detector(families=family, quad_decimate=decimate, nthreads=1)
    times = []
    n = 0
    for _ in range(repeats):
        t0 = time.perf_counter()
        n = len(det.detect(img))
        times.append((time.perf_counter() - t0) * 1000)
    times.sort()
    print(f"pupil_apriltags {decimate} {times[len(times) // 2]:.3f} {n}")


if __name__ == "__main__":
    main()
