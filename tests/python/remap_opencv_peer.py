"""OpenCV side of skytrack-undistort's remap interop test (crates/skytrack-undistort/tests/opencv_remap.rs).

usage: remap_opencv_peer.py WORKDIR

WORKDIR/cases.txt has one line per case: NAME WIDTH HEIGHT SRC_WIDTH SRC_HEIGHT CHANNELS.
For each case reads NAME.map_x.f32 and NAME.map_y.f32 (float32, WIDTH x HEIGHT) and
NAME.src.u8 (SRC_HEIGHT x SRC_WIDTH x CHANNELS), converts the maps to fixed point with
cv2.convertMaps(CV_16SC2), runs cv2.remap(INTER_LINEAR, BORDER_CONSTANT 0) with one thread and
writes NAME.out.u8. Prints "ok N" with the number of cases.
"""
import sys
from pathlib import Path

import cv2
import numpy as np

work = Path(sys.argv[1])
cv2.setNumThreads(1)
cases = [line.split() for line in (work / "cases.txt").read_text().splitlines() if line.strip()]
for name, w, h, sw, sh, c in cases:
    w, h, sw, sh, c = int(w), int(h), int(sw), int(sh), int(c)
    map_x = np.fromfile(work / f"{name}.map_x.f32", np.float32).reshape(h, w)
    map_y = np.fromfile(work / f"{name}.map_y.f32", np.float32).reshape(h, w)
    src = np.fromfile(work / f"{name}.src.u8", np.uint8)
    src = src.reshape(sh, sw) if c == 1 else src.reshape(sh, sw, c)
    fixed_xy, fixed_frac = cv2.convertMaps(map_x, map_y, cv2.CV_16SC2)
    out = cv2.remap(src, fixed_xy, fixed_frac, cv2.INTER_LINEAR,
                    borderMode=cv2.BORDER_CONSTANT, borderValue=0)
    np.ascontiguousarray(out).tofile(work / f"{name}.out.u8")
print(f"ok {len(cases)}")
