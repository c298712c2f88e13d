"""OpenCV peer for skytrack-camera's interop tests.

usage: camera_opencv.py WORKDIR PARAMS_JSON

PARAMS_JSON: {"model": "plumb_bob"|"rational_polynomial"|"equidistant", "width": W, "height": H,
              "k": [9 row-major], "d": [...], "new_k": {"0": [9], "1": [9]}}
Reads WORKDIR/points3d.npy (N x 3, float64) and WORKDIR/pixels.npy (M x 2, float64) and writes
  projected.npy   N x 2  projectPoints (fisheye: cv2.fisheye.projectPoints)
  undistorted.npy M x 2  normalized coordinates from undistortPoints iterated to convergence:
                         the default criteria run exactly 5 iterations, which is off by several
                         hundredths of a pixel at the corners of strongly distorted lenses
  map_<a>_x.npy, map_<a>_y.npy  initUndistortRectifyMap (CV_32FC1) to new_k[a]
  newk_converged.npy 2 x 4  (fx, fy, cx, cy) of getOptimalNewCameraMatrix for alpha 0 and 1, built
                  the way OpenCV builds it but with the border undistorted to convergence (for
                  fisheye, with cv2.fisheye.undistortPoints: OpenCV has no fisheye version of it)
  newk_opencv.npy   2 x 4  cv2.getOptimalNewCameraMatrix itself (not written for fisheye)
"""
import json
import sys
from pathlib import Path

import cv2
import numpy as np

work = Path(sys.argv[1])
params = json.loads(sys.argv[2])
model = params["model"]
w, h = params["width"], params["height"]
K = np.array(params["k"], np.float64).reshape(3, 3)
D = np.array(params["d"], np.float64)
fisheye = model == "equidistant"
TIGHT = (cv2.TERM_CRITERIA_COUNT + cv2.TERM_CRITERIA_EPS, 1000, 1e-14)

points = np.load(work / "points3d.npy").reshape(-1, 1, 3)
zero = np.zeros(3)
if fisheye:
    projected, _ = cv2.fisheye.projectPoints(points, zero, zero, K, D)
else:
    projected, _ = cv2.projectPoints(points, zero, zero, K, D)
np.save(work / "projected.npy", projected.reshape(-1, 2))


def undistort(pixels, criteria):
    pixels = pixels.reshape(-1, 1, 2)
    if fisheye:
        out = cv2.fisheye.undistortPoints(pixels, K, D, criteria=criteria)
    elif criteria is None:
        out = cv2.undistortPoints(pixels, K, D)
    else:
        out = cv2.undistortPoints(pixels, K, D, criteria=criteria)
    return out.reshape(-1, 2)


pixels = np.load(work / "pixels.npy")
np.save(work / "undistorted.npy", undistort(pixels, TIGHT))

for alpha, new_k in params["new_k"].items():
    new_k = np.array(new_k, np.float64).reshape(3, 3)
    if fisheye:
        mx, my = cv2.fisheye.initUndistortRectifyMap(K, D, np.eye(3), new_k, (w, h), cv2.CV_32FC1)
    else:
        mx, my = cv2.initUndistortRectifyMap(K, D, np.eye(3), new_k, (w, h), cv2.CV_32FC1)
    np.save(work / f"map_{alpha}_x.npy", mx)
    np.save(work / f"map_{alpha}_y.npy", my)


def optimal(alpha, criteria):
    """getOptimalNewCameraMatrix's construction (calib3d getUndistortRectangles, 9x9 grid)."""
    n = 9
    grid = np.array([[x * (w - 1) / (n - 1), y * (h - 1) / (n - 1)] for y in range(n) for x in range(n)])
    u = undistort(grid, criteria).reshape(n, n, 2)
    ix0, ix1 = u[:, 0, 0].max(), u[:, -1, 0].min()
    iy0, iy1 = u[0, :, 1].max(), u[-1, :, 1].min()
    o = u.reshape(-1, 2)
    ox0, ox1, oy0, oy1 = o[:, 0].min(), o[:, 0].max(), o[:, 1].min(), o[:, 1].max()
    fx0, fy0 = (w - 1) / (ix1 - ix0), (h - 1) / (iy1 - iy0)
    fx1, fy1 = (w - 1) / (ox1 - ox0), (h - 1) / (oy1 - oy0)
    a = alpha
    return [fx0 * (1 - a) + fx1 * a, fy0 * (1 - a) + fy1 * a,
            -fx0 * ix0 * (1 - a) - fx1 * ox0 * a, -fy0 * iy0 * (1 - a) - fy1 * oy0 * a]


converged, opencv = [], []
for alpha in (0, 1):
    converged.append(optimal(alpha, TIGHT))
    if not fisheye:
        m, _ = cv2.getOptimalNewCameraMatrix(K, D, (w, h), alpha)
        opencv.append([m[0, 0], m[1, 1], m[0, 2], m[1, 2]])
        # the re-implementation must reproduce OpenCV exactly with OpenCV's own 5 iterations
        default = optimal(alpha, None)
        assert np.allclose(default, opencv[-1], rtol=0, atol=1e-9), (default, opencv[-1])
np.save(work / "newk_converged.npy", np.array(converged, np.float64))
if opencv:
    np.save(work / "newk_opencv.npy", np.array(opencv, np.float64))
print("ok", cv2.__version__)
