"""OpenCV peer for skytrack-image: runs the cvtColor conversions named in a manifest.

Usage: image_opencv.py MANIFEST
Each manifest line is `OP WIDTH HEIGHT IN OUT` (OP such as `bayer_bgr:rggb`, `bayer_bgr:BG`): IN holds the packed input bytes, OUT receives the
packed output bytes. ROS Bayer names map onto OpenCV 5's explicit layout codes
(COLOR_BayerRGGB2BGR == legacy COLOR_BayerBG2BGR); the script fails if they are missing.
"""
import sys

import cv2
import numpy as np

BAYER = {"rggb": "RGGB", "bggr": "BGGR", "gbrg": "GBRG", "grbg": "GRBG"}


def convert(op, w, h, data):
    kind, _, arg = op.partition(":")
    if kind in ("bayer_bgr", "bayer_gray"):
        src = np.frombuffer(data, np.uint8).reshape(h, w)
        to = "BGR" if kind == "bayer_bgr" else "GRAY"
        # Lower case: a ROS layout (rggb); upper case: an OpenCV legacy name (BG), to check the mapping.
        name = BAYER[arg] if arg in BAYER else arg
        return cv2.cvtColor(src, getattr(cv2, f"COLOR_Bayer{name}2{to}"))
    if kind == "bgr2gray":
        return cv2.cvtColor(np.frombuffer(data, np.uint8).reshape(h, w, 3), cv2.COLOR_BGR2GRAY)
    if kind == "yuv2bgr":
        code = {"uyvy": cv2.COLOR_YUV2BGR_UYVY, "yuy2": cv2.COLOR_YUV2BGR_YUY2}[arg]
        return cv2.cvtColor(np.frombuffer(data, np.uint8).reshape(h, w, 2), code)
    if kind == "yuv2bgr2gray":
        code = {"uyvy": cv2.COLOR_YUV2BGR_UYVY, "yuy2": cv2.COLOR_YUV2BGR_YUY2}[arg]
        bgr = cv2.cvtColor(np.frombuffer(data, np.uint8).reshape(h, w, 2), code)
        return cv2.cvtColor(bgr, cv2.COLOR_BGR2GRAY)
    if kind == "bgr2yuv":
        code = {"uyvy": cv2.COLOR_BGR2YUV_UYVY, "yuy2": cv2.COLOR_BGR2YUV_YUY2}[arg]
        return cv2.cvtColor(np.frombuffer(data, np.uint8).reshape(h, w, 3), code)
    if kind == "jpeg_decode":
        return cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_COLOR)
    raise SystemExit(f"unknown op {op!r}")


def main():
    if len(sys.argv) != 2:
        raise SystemExit(__doc__)
    with open(sys.argv[1]) as f:
        for line in f:
            if not line.strip():
                continue
            op, w, h, src, dst = line.split()
            with open(src, "rb") as fi:
                out = convert(op, int(w), int(h), fi.read())
            with open(dst, "wb") as fo:
                fo.write(np.ascontiguousarray(out).tobytes())
    print("opencv", cv2.__version__)


if __name__ == "__main__":
    main()
